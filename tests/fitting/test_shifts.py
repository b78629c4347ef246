"""Breath-hold shift correction: estimates against the phantoms' true shifts, the gauge, errors, outputs."""

import json

import numpy as np
import pytest

from meshrecon.cli import main
from meshrecon.dvs.sampling import sample_labels
from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.shifts import ShiftModel
from meshrecon.io.volumes import read_labels
from meshrecon.lv.phantoms import breath_hold_shifts, lax_slice, sax_stack
from meshrecon.outputs import fit_report

from _cli import entries, mk, one_line_error


def _detrended(e, deg=3):
    """``e`` less its polynomial of degree ``deg`` along the stack (what a stack alone cannot show)."""
    X = np.vander(np.arange(e.shape[0]) - (e.shape[0] - 1) / 2.0, deg + 1)
    return e - X @ np.linalg.lstsq(X, e, rcond=None)[0]


@pytest.mark.slow
def test_shifts_recovered_with_long_axis_reference(ed, truth):
    n, rms = 5, 2.0
    vols = [sax_stack(ed, n_slices=n, shift_mm=rms, seed=3), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    true = breath_hold_shifts(ed, n, rms, seed=3)
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts="inplane"))
    rows = r.shifts["slices"]
    est = np.array([row["shift_world_mm"] for row in rows[:n]])
    err = float(np.sqrt(np.mean(np.sum((est - true) ** 2, axis=1))))
    assert err < 0.2, err  # measured 0.14 mm (of 2 mm RMS)
    assert not any(row["shifted"] for row in rows[n:])  # the long-axis slices are the reference
    # against the truth, not the corrected fit's own mesh: 0.9821 corrected, 0.8805 uncorrected
    plain = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts="none"))
    dice, dice_plain = mesh_dice(r.V, r.F, truth, 2), mesh_dice(plain.V, plain.F, truth, 2)
    assert dice > 0.977 and dice > dice_plain + 0.09, (dice, dice_plain)
    assert fit_report(r)["shifts"]["n_shifted"] == n


def test_initial_shifts_from_the_centroid_curve(ed):
    """Without a reference, the pre-step alone recovers the shifts up to the unobservable mean and trend."""
    n, rms = 9, 4.0
    vols = [sax_stack(ed, n_slices=n, slice_spacing=9.0, shift_mm=rms, seed=5)]
    samples = sample_labels(vols, 2)
    m = ShiftModel.build(vols, samples, FitOptions(myo=2, shifts="inplane"))
    est = (m.initial[:, :1] * m.axes[:, 0] + m.initial[:, 1:] * m.axes[:, 1])[:n]
    true = breath_hold_shifts(ed, n, rms, seed=5)
    err = np.sqrt(np.mean(np.sum(_detrended(est - true) ** 2, axis=1)))
    raw = np.sqrt(np.mean(np.sum(_detrended(true) ** 2, axis=1)))
    assert err < 0.1 and raw > 3.0, (err, raw)  # measured 0.047 mm of 3.78 mm (less mean and trend)
    np.testing.assert_allclose(m.shifts[m.shifted].mean(axis=0), 0.0, atol=1e-9)  # the gauge
    assert "no long-axis reference" in m.notes[0]


def test_auto_on_a_stack_alone_only_where_the_centres_stray(ed):
    """An aligned stack alone is left alone (its centres follow a smooth curve: anatomy); a misregistered
    one is corrected, with the stack-alone prior; a given width is kept."""
    from meshrecon.fitting.shifts import DETECT_MM, STACK_ALONE_SIGMA_MM

    def model(rms, mode="auto", **kw):
        vols = [sax_stack(ed, n_slices=9, slice_spacing=9.0, shift_mm=rms, seed=3)]
        notes = []
        m = ShiftModel.build(vols, sample_labels(vols, 2), FitOptions(myo=2, shifts=mode, **kw), notes=notes)
        return m, notes

    aligned, notes = model(0.0)
    assert aligned is None and "shifts: auto: off" in notes[0]
    moved, _ = model(2.0)
    assert moved is not None and moved.sigma_mm == STACK_ALONE_SIGMA_MM
    assert moved.evidence["stray_mm"] > DETECT_MM
    forced, _ = model(0.0, "inplane")
    assert forced is not None and forced.evidence["stray_mm"] < DETECT_MM
    given, _ = model(2.0, shift_sigma_mm=0.7)
    assert given.sigma_mm == 0.7 and given.sigma_source == "given"


def test_with_long_axis_planes_the_crossings_start_and_hold_the_shifts(ed):
    from meshrecon.fitting.shifts import CROSSING_SIGMA_MM

    n, rms = 9, 2.0
    vols = [sax_stack(ed, n_slices=n, slice_spacing=9.0, shift_mm=rms, seed=3), lax_slice(ed, "4ch"),
            lax_slice(ed, "2ch")]
    m = ShiftModel.build(vols, sample_labels(vols, 2), FitOptions(myo=2, cavity=1))
    true = breath_hold_shifts(ed, n, rms, seed=3)
    start = (m.initial[:, :1] * m.axes[:, 0] + m.initial[:, 1:] * m.axes[:, 1])[:n]
    crossed = m.slice_sigma[:n] == CROSSING_SIGMA_MM
    assert crossed.sum() >= 5 and m.evidence["method"] == "plane crossings"
    err = np.sqrt(np.mean(np.sum((start - true)[crossed] ** 2, axis=1)))
    assert err < 0.5, err  # 0.445 mm from the images alone, before any fit
    np.testing.assert_allclose(m.centre, m.initial)
    assert m.sigma_source.startswith("plane crossings")


@pytest.mark.parametrize("seed", [0, 2])
def test_a_tilted_base_is_not_taken_for_misregistration(seed):
    """A stack cut by a tilted base holds crescents and, above it, slivers of wall: their centroids lean
    (the centroid pre-step read 3.8 mm RMS of shifts into seed 2's aligned stack, and its prior then let
    the slices wander: 3-D Dice 0.82). The pre-step uses the circles through the wall and ignores
    slices whose wall does not go half round."""
    from meshrecon.lv.phantoms import realistic_case

    vol = realistic_case(seed, sax_above_mm=16.0)["sax"]
    m = ShiftModel.build([vol], sample_labels([vol], 2), FitOptions(myo=2, cavity=1, shifts="inplane"))
    pre = np.sqrt(np.mean(np.sum(m.initial[m.shifted] ** 2, axis=1)))
    assert pre < 0.3 and m.sigma_mm <= 1.0, (pre, m.sigma_mm)  # measured 0.21 and 0.045 mm RMS
    assert np.abs(m.initial[m.shifted]).max() < 0.4


@pytest.mark.slow
def test_a_stack_above_a_tilted_base_fits_with_automatic_shifts():
    from meshrecon.lv.phantoms import dense_stack, realistic_case

    case = realistic_case(2, sax_above_mm=16.0)
    r = fit_labels([case["sax"]], FitOptions(myo=2, cavity=1, rv=3))
    assert r.shifts is None or r.shifts["sigma_mm"] <= 1.0
    assert mesh_dice(r.V, r.F, dense_stack(case["phantom"], spacing=(2.0, 2.0, 2.0)), 2) > 0.966  # 0.9713; 0.82 before


@pytest.mark.slow
def test_correction_does_no_harm_on_an_aligned_stack(ed, truth):
    vols = [sax_stack(ed, n_slices=9, slice_spacing=9.0), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    plain = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts="none"))
    corr = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts="inplane"))
    assert corr.shifts["rms_mm"] < 0.15, corr.shifts["rms_mm"]  # 0.118: the crossings read a twelfth of a pixel
    assert mesh_dice(corr.V, corr.F, truth, 2) > mesh_dice(plain.V, plain.F, truth, 2) - 0.003


def test_slices_without_myocardium_get_no_shift(ed):
    vols = [sax_stack(ed, n_slices=8, shift_mm=2.0, seed=1)]  # 16 mm apart: the last planes pass the apex
    samples = sample_labels(vols, 2)
    m = ShiftModel.build(vols, samples, FitOptions(myo=2, shifts="inplane"))
    pos = samples.labels > 0.5
    empty = np.bincount(samples.slice_ids[pos], minlength=samples.n_slices) == 0
    assert empty.any() and not m.shifted[empty].any() and np.all(m.shifts[empty] == 0)


def test_auto_needs_a_stack_of_three_and_requests_are_checked(ed):
    two = [sax_stack(ed, n_slices=2)]
    samples = sample_labels(two, 2)
    assert ShiftModel.build(two, samples, FitOptions(myo=2, shifts="auto")) is None
    one = [lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    with pytest.raises(ValueError, match="at least two image slices with myocardium that can move"):
        ShiftModel.build(one, sample_labels(one, 2), FitOptions(myo=2, shifts="inplane"))
    for bad in (0.0, -1.0, float("nan"), True, "3"):
        with pytest.raises(ValueError, match="shift_sigma_mm: the prior's standard deviation must be a positive"):
            FitOptions(myo=2, shift_sigma_mm=bad)
    with pytest.raises(ValueError, match="shifts: expected one of 'auto', 'none', 'inplane'"):
        FitOptions(myo=2, shifts="rigid")


def test_cli_refuses_an_absurd_prior_and_a_single_slice(tmp_path, capsys):
    from meshrecon.lv.sample_data import sample_paths

    p = sample_paths()
    assert main(["fit", p["ed_sax"], "--myo", "2", "--shift-sigma", "0", "--quiet", "--out", str(tmp_path / "o")]) == 2
    assert "--shift-sigma: the prior's standard deviation" in one_line_error(capsys.readouterr().err, "fit")
    assert main(["fit", p["ed_lax_4ch"], p["ed_lax_2ch"], "--myo", "2", "--shifts", "inplane", "--quiet",
                 "--out", str(tmp_path / "o")]) == 2
    assert "single-slice inputs are the reference" in one_line_error(capsys.readouterr().err, "fit")
    assert entries(tmp_path) == []


@pytest.mark.slow
def test_cli_reports_and_writes_corrected_inputs(tmp_path, capsys, ed):
    def shifted(d, A):
        v = sax_stack(ed, n_slices=5, shift_mm=3.0, seed=2)
        return v.labels.astype(np.int64), v.affine

    src = mk(tmp_path / "sax.nii.gz", shifted)
    out = tmp_path / "o"
    rc = main(["fit", src, "--myo", "2", "--cavity", "1", "--rv", "3", "--quiet", "--write-corrected", "--out",
               str(out)])
    assert rc == 0, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    rows = rep["shifts"]["slices"]
    assert len(rows) == 5 and all(len(r["shift_world_mm"]) == 3 and len(r["shift_image_mm"]) == 2 for r in rows)
    assert all("dice_before" in r and "dice_after" in r for r in rows)
    assert rep["outputs"]["corrected"] == ["corrected/sax.nii.gz"]
    fixed = read_labels(out / "corrected" / "sax.nii.gz")
    orig = read_labels(src)
    np.testing.assert_allclose(fixed.affine, orig.affine)  # same geometry, labels moved
    assert fixed.shape == orig.shape and not np.array_equal(fixed.labels, orig.labels)
    # the corrected stack is better aligned: its slices' myocardium centroids lie closer to a line
    def scatter(v):
        ijk = v.indices_of(2).astype(float)
        c = np.array([v.voxel_to_world(ijk[ijk[:, 2] == k]).mean(0) for k in range(5)])
        return np.sqrt(np.mean(np.sum(_detrended(c) ** 2, axis=1)))
    assert scatter(fixed) < 0.7 * scatter(orig)
