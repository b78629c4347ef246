"""The defaults on real hearts (the shipped ``data_samples/real`` cases): no default-on feature may cost Dice,
and a cycle of two frames far apart reaches both."""

import json

import numpy as np
import pytest

from meshrecon.cli import main
from meshrecon.evaluation.real import NO_HARM_TOLERANCE, read_cases, run_real_benchmark
from meshrecon.io.cine import write_cine
from meshrecon.io.volumes import LabelVolume, read_labels

from _real import REAL


def _rows(names, **kw):
    return list(run_real_benchmark(REAL, names, **kw))


def _default_row(name, **overrides):
    """The benchmark's score of one case fitted once, with the defaults and ``overrides``."""
    from meshrecon.evaluation.real import _Truths, fit_case, score_fit

    case = next(c for c in read_cases(REAL) if c["name"] == name)
    return score_fit(fit_case([read_labels(p) for p in case["inputs"]], case, **overrides)[0], case, _Truths())


@pytest.fixture(scope="module")
def patient_planes():
    """The real patient's ES 6 + 5 planes as the benchmark fits them: the defaults, ``--shifts none``, and
    2 mm RMS of breath-hold shifts (seed 2) corrected and not (four fits shared by two tests; the ED
    planes' fits take half as long again, and its default is 0.001 below its uncorrected fit there)."""
    return _rows(["bivme_patient1_ES_sax6_lax5"], ablations=False, shift_rms=(2.0,), seeds=(2,))


@pytest.mark.slow
def test_shift_correction_does_no_harm_with_long_axis_planes(patient_planes):
    """The real patient's 6 short-axis + 5 long-axis planes: the crossings hold the slices where they are
    (before, at ED: the shape fit moved them 0.67 mm RMS to suit the template, -0.005 Dice)."""
    rows = patient_planes
    fit = {r["setting"]: r for r in rows if r["name"].endswith("lax5")}
    summary = next(r for r in rows if r["name"].endswith("/ablation"))
    assert fit["default"]["dice_3d"] >= fit["shifts_none"]["dice_3d"] - NO_HARM_TOLERANCE, fit  # 0.9435, 0.9426
    assert summary["no_harm"]
    assert fit["default"]["dice_3d"] > 0.940, fit["default"]  # 0.9435 measured (81 modes from 11 planes)
    assert fit["default"]["gar"] > 0.98  # 0.9845 (the quality term)
    assert fit["default"]["shift_rms_mm"] < 0.35  # 0.24: the crossings' pixel noise, not anatomy


def test_a_stack_alone_that_is_aligned_is_left_alone(capsys):
    """The UK Biobank-style 10 mm stack: its centreline bends ~10 mm, which a stack alone cannot tell from
    misregistration; "auto" reads no stray beyond a smooth curve and leaves the correction off (before:
    1.97 mm RMS of shifts read into an aligned stack, 0.889 Dice)."""
    assert main(["benchmark", "--real", str(REAL), "--real-cases", "ukbb_ED_10mm", "--no-ablations",
                 "--shift-rms", "--sample-seeds", "1", "--no-ceiling"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    fit = {r["setting"]: r for r in rows if r["name"] == "real/ukbb_ED_10mm"}
    seeds = next(r for r in rows if r["name"] == "real/ukbb_ED_10mm/seeds")
    assert seeds["seeds"] == [0, 1] and seeds["dice_3d"][0] == fit["default"]["dice_3d"]
    assert seeds["max"] - seeds["min"] < 0.004, seeds  # 0.9649 and 0.9645: the sampling hardly matters here
    assert not any(r["name"].endswith("/ceiling") for r in rows)
    # "auto" left the correction off, so the uncorrected fit is the default's own, not fitted again
    assert fit["default"]["shift_rms_mm"] is None and fit["shifts_none"]["same_fit_as"] == "default"
    assert "same_fit_as" not in fit["default"] and fit["default"]["dice_3d"] == fit["shifts_none"]["dice_3d"]
    assert fit["default"]["dice_3d"] > 0.960, fit  # 0.9644-0.9649 (81 modes from 10 planes; 49 gave 0.9587)
    assert fit["default"]["gar"] > 0.99 and fit["default"]["hd95_mm"] < 1.5


def test_an_unseen_base_is_placed_above_the_last_slice_and_held_there():
    """The UK Biobank-style 5-slice ED stack holds the wall all round in its last slice: the base is above it,
    unseen. Before, the similarity left the rim 1-2 mm above that slice: cavity -5.4 %, HD95 2.2 mm, 0.926."""
    fit = _default_row("ukbb_ED_sax5")
    assert fit["dice_3d"] > 0.9225, fit  # 0.9273
    assert abs(fit["cavity_error_pct"]) < 2.5 and fit["hd95_mm"] < 1.8, fit  # -1.84 %, 1.58 mm


@pytest.mark.slow
def test_the_base_block_does_no_harm_on_a_stack_that_stops_below_the_base():
    """The UK Biobank-style ES 10 mm stack: 3 of 24 sectors end below its last slice (the outflow tract's notch).
    Before, the censored fit read them as a 16-degree tilt and the base block cost 0.0037 (0.9769 against
    0.9806 with --base none)."""
    fit, flat = _default_row("ukbb_ES_10mm"), _default_row("ukbb_ES_10mm", base="none")
    assert fit["dice_3d"] >= flat["dice_3d"] - NO_HARM_TOLERANCE, (fit, flat)  # 0.9793 against 0.9769
    assert fit["dice_3d"] > 0.9745, fit  # 0.9793
    assert abs(fit["cavity_error_pct"]) < 1.7, fit  # +1.20 % (-1.2 before the base block)


@pytest.mark.slow
def test_a_real_dense_label_gets_the_modes_it_needs():
    """The UK Biobank-style ES label itself (1.25 x 1.25 x 2 mm): 225 modes on 4 000 faces reach 0.9903; 81 on 2 000
    reached 0.9866, 49 with 16 000 points 0.9794."""
    fit = _default_row("ukbb_ES_dense")
    assert fit["dice_3d"] > 0.9853 and fit["gar"] > 0.99 and fit["hd95_mm"] < 0.8, fit  # 0.9902, 1.000, 0.52 mm


@pytest.mark.slow
def test_a_real_stack_with_breath_hold_shifts_is_corrected_through_the_long_axis_planes(patient_planes):
    row = next(r for r in patient_planes if r["name"].endswith("/shifted"))
    assert row["dice_uncorrected"] < row["dice_clean"] - 0.04  # 0.8979 against 0.9435
    assert row["recovered_pct"] > 90 and row["shift_error_mm"] < 0.4, row  # 102.4 %, 0.23 mm


def _two_frames(tmp_path):
    """The UKBB-style ED and ES labels as one 4-D file of 11 slices 10 mm apart (what users have whose files
    hold ED and ES only)."""
    frames = []
    for phase in ("ED", "ES"):
        v = read_labels(REAL / "ukbb" / f"truth_{phase}.nii.gz")
        A = v.affine.copy()
        A[:3, 3] += 4 * A[:3, 2]
        A[:3, 2] *= 5
        frames.append(LabelVolume(np.ascontiguousarray(v.labels[:, :, 4::5]), A))
    path = tmp_path / "edes.nii.gz"
    write_cine(path, frames)
    return path


@pytest.mark.slow
def test_a_cycle_of_two_frames_far_apart_reaches_both(tmp_path, capsys):
    """Before: the ES frame, warm-started from ED, stayed near it (ESV 78 ml for 56, EF 47.6 for 64.1)."""
    out = tmp_path / "cyc"
    assert main(["cycle", str(_two_frames(tmp_path)), "--myo", "2", "--cavity", "1", "--rv", "4", "--no-animation",
                 "--quiet", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "frames far apart in the motion); fitted again from the template: kept" in err
    rep = json.loads((out / "report.json").read_text())
    truth_ef = 100 * (1 - 56.1 / 156.29)
    assert abs(rep["ef_pct"] - truth_ef) < 2.0, rep["ef_pct"]  # 65.2
    assert abs(rep["esv_ml"] - 56.1) / 56.1 < 0.07, rep["esv_ml"]  # 53.0 (-5.5 %)


@pytest.mark.slow
def test_a_fit_that_loses_a_plane_is_refitted_with_the_next_seed():
    """The patient's 6-plane ED stack alone, sampling seed 1: the 9-mode stage drops the mesh below the top
    plane and no later stage brings it back (before: that plane's Dice 0, 3-D Dice 0.870, cavity -9 %,
    every stage converged, no warning); seed 2 reaches it."""
    from meshrecon.evaluation.real import _Truths, fit_case, score_fit
    from meshrecon.fitting.lost_planes import lost_planes

    case = next(c for c in read_cases(REAL) if c["name"] == "bivme_patient1_ED_sax6_lax5")
    vols = [read_labels(case["inputs"][0])]
    r, _ = fit_case(vols, case, seed=1)
    assert r.options.seed == 2, r.warnings
    warning = next(w for w in r.warnings if w.startswith("planes lost: with sampling seed 1"))
    assert "plane 0 (" in warning and "kept seed 2, which reaches every plane" in warning, warning
    assert lost_planes(r.V, r.F, vols, 2) == []
    row = score_fit(r, case, _Truths())
    assert row["dice_3d"] > 0.892 and abs(row["cavity_error_pct"]) < 4.0, row  # 0.8970, -3.3 %


def test_a_truth_that_is_a_cases_input_is_not_fitted_again_as_the_ceiling():
    from meshrecon.evaluation.real import _ceiling_rows, _Truths

    dense = [c for c in read_cases(REAL) if len(c["inputs"]) == 1 and c["inputs"][0] == c.get("truth")]
    assert dense, "the shipped cases include a dense truth fitted as it is"
    assert list(_ceiling_rows(dense, _Truths())) == []


def test_cases_are_checked_before_any_fit(tmp_path):
    with pytest.raises(FileNotFoundError, match="expected a folder with cases.json"):
        read_cases(tmp_path)
    (tmp_path / "cases.json").write_text(json.dumps({"cases": [{"name": "x", "inputs": ["missing.nii.gz"],
                                                                "labels": {"myo": 2}}]}))
    with pytest.raises(FileNotFoundError, match="case 'x' names .*missing.nii.gz, which does not exist"):
        read_cases(tmp_path)
    with pytest.raises(ValueError, match="cases: nope not in"):
        list(run_real_benchmark(REAL, ["nope"]))
    assert {c["name"] for c in read_cases(REAL)} >= {"ukbb_ED_10mm", "bivme_patient1_ED_sax6_lax5"}


def test_a_cases_file_without_a_list_and_a_folder_without_one_are_refused(tmp_path, capsys):
    from _cli import one_line_error

    (tmp_path / "cases.json").write_text(json.dumps({"cases": {}}))
    with pytest.raises(ValueError, match="expected a 'cases' list, found dict"):
        read_cases(tmp_path)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["benchmark", "--real", str(empty), "--shift-rms"]) == 2
    assert "expected a folder with cases.json" in one_line_error(capsys.readouterr().err, "benchmark")


@pytest.mark.parametrize("name", ["quality_weight", "cavity_weight"])
def test_the_new_weights_are_checked(name):
    from meshrecon.fitting import FitOptions

    with pytest.raises(ValueError, match=name):
        FitOptions(myo=2, **{name: -1.0})
    with pytest.raises(TypeError, match=name):
        FitOptions(myo=2, **{name: "1"})
    assert getattr(FitOptions(myo=2, **{name: 0.0}), name) == 0.0
