"""Cause C of the hostile trial: implausible voxel sizes, heart sizes and inputs without orientation."""

import pytest

from _cli import LABELS, SAMPLES, entries, mk, one_line_error, run


def _scaled(factor):
    def change(d, A):
        A[:3] *= factor
        return d, A
    return change


@pytest.mark.parametrize("factor", [1e-3, 1e6, 1e-6])
def test_implausible_voxel_size_is_refused(tmp_path, capsys, factor):
    src = mk(tmp_path / "v.nii.gz", _scaled(factor))
    rc, out, err = run(["fit", src, *LABELS, "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = one_line_error(err, "fit")
    assert "v.nii.gz: voxel size" in line and "outside the plausible range 0.1..20 mm" in line
    assert "--spacing-range" in line and "singular" not in line
    assert entries(tmp_path) == ["v.nii.gz"]


def test_spacing_range_overrides_and_the_heart_size_check_follows(tmp_path, capsys):
    src = mk(tmp_path / "v.nii.gz", _scaled(0.03))  # 0.045 mm pixels: a 3 mm "heart"
    rc, out, err = run(["fit", src, *LABELS, "--spacing-range", "0.01", "20", "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = one_line_error(err, "fit")
    assert "myocardium (label 2): spans" in line and "outside the plausible 5..300 mm" in line
    assert "--skip-checks" in line
    assert entries(tmp_path) == ["v.nii.gz"]


def test_bad_spacing_range_is_refused(tmp_path, capsys):
    rc, out, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--spacing-range", "5", "1", "--out", tmp_path / "o"],
                       capsys)
    assert rc == 2 and "--spacing-range: expected 0 < low < high" in one_line_error(err, "fit")


def test_input_without_orientation_is_refused_when_combined(tmp_path, capsys):
    def no_orientation(d, A):
        def header(img):
            img.set_sform(None, code=0)
            img.set_qform(None, code=0)
        return d, A, header

    lax = mk(tmp_path / "lax.nii.gz", no_orientation, name="ed_lax_4ch")
    rc, out, err = run(["fit", SAMPLES["ed_sax"], lax, *LABELS, "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = one_line_error(err, "fit")
    assert "lax.nii.gz: has neither sform nor qform" in line and "cannot be combined" in line
    assert entries(tmp_path) == ["lax.nii.gz"]
