"""The plausibility checks: swapped labels named as such, and the check passed or skipped."""


import pytest

from meshrecon.io.volumes import read_labels

from _cli import SAMPLES, entries, one_line_error, run


def test_wrong_preset_is_reported_as_swapped_labels(tmp_path, capsys):
    # the samples follow UK Biobank (myo 2, cavity 1, RV 3); ACDC says cavity 3, RV 1
    rc, out, err = run(["fit", SAMPLES["ed_sax"], "--preset", "acdc", "--quiet", "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = one_line_error(err, "fit")
    assert "the labels look swapped" in line and "label 3 (given as the cavity)" in line
    assert "label 1 (given as the right ventricle)" in line and "--preset" in line
    assert entries(tmp_path) == []


def test_label_check_passes_the_right_preset_and_can_be_skipped(tmp_path):
    from meshrecon.fitting.plausibility import check_label_geometry

    v = [read_labels(SAMPLES["ed_sax"]), read_labels(SAMPLES["ed_lax_4ch"])]
    check_label_geometry(v, 2, 1, 3)  # right: no error
    with pytest.raises(ValueError, match="look wrong: label 3 \\(given as the cavity\\)"):
        check_label_geometry(v, 2, 3, None)


def test_label_check_passes_a_dense_volume_oblique_to_the_heart():
    # the real patient's 1 mm truth labels lie on scanner axes, oblique to its long axis: near
    # the base and apex a plane cuts the wall as an open C, whose holes do not fill (they held
    # 55 % of this cavity, 37 % of the end-systolic one, which was refused); the hull holds it all
    from meshrecon.fitting.plausibility import _inside_fraction, check_label_geometry

    from _real import REAL

    v = read_labels(REAL / "bivme_patient1" / "truth_F24.nii.gz")
    frac = {k: a / b for k, (a, b) in _inside_fraction(v, 2, {"cavity": 1, "rv": 3}).items()}
    assert frac["cavity"] > 0.99 and frac["rv"] < 0.15, frac
    check_label_geometry([v], 2, 1, 3)
    with pytest.raises(ValueError, match="look swapped"):
        check_label_geometry([v], 2, 3, 1)
