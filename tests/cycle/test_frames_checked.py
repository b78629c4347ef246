"""Cycles that make no sense are refused (before any fit where the inputs show it), and the
command line says which frames it used and names its own options in errors."""

import nibabel as nib
import numpy as np
import pytest

from meshrecon.cycle.fit import FRAME_COUNT_RATIO, check_cycle_frames
from meshrecon.io.cine import read_cine, write_cine
from meshrecon.io.volumes import LabelVolume, write_labels
from meshrecon.lv.phantoms import cardiac_cycle, cine_stack

from _cli import LABELS, entries, one_line_error, run

FAST = ["--faces", "800", "--modes", "25", "--no-animation"]


@pytest.fixture(scope="module")
def cine(tmp_path_factory, ed):
    d = tmp_path_factory.mktemp("cine_inputs")
    frames = cine_stack(cardiac_cycle(ed, 6), n_slices=8)
    write_cine(d / "sax.nii.gz", frames, time_step_ms=50.0)
    return d, frames


def _refused(argv, capsys, tmp_path, msg):
    rc, _, err = run(["cycle", *argv, *LABELS, "--out", tmp_path / "o"], capsys)
    line = one_line_error(err, "cycle")
    assert rc == 2 and msg in line, err
    assert "o" not in entries(tmp_path)
    return err


def test_ed_and_es_that_cannot_be_a_cycle(cine, tmp_path, capsys):
    """--ed 2 --es 2 gave EF 0, --frames 0:5:4 --ed 4 --es 0 gave EF -104.8 %: both exit 0."""
    d, _ = cine
    _refused([d / "sax.nii.gz", "--ed", "2", "--es", "2"], capsys, tmp_path, "--ed and --es: both are frame 2")
    _refused([d / "sax.nii.gz", "--frames", "0:5:4", "--ed", "4", "--es", "0"], capsys, tmp_path,
             "--es: frame 0 comes before the end-diastole frame 4")


def test_the_same_frame_twice_is_no_cycle(cine, tmp_path, capsys):
    """The same file given twice as two frames gave EF 0 and exit 0."""
    d, frames = cine
    one = tmp_path / "f0.nii.gz"
    write_labels(one, frames[0].labels, frames[0].affine)
    _refused([one, one], capsys, tmp_path, "is given twice")
    copy = tmp_path / "f0_copy.nii.gz"
    write_labels(copy, frames[0].labels, frames[0].affine)
    _refused([one, copy], capsys, tmp_path, "all 2 selected frames are identical: there is no motion to measure")


def test_time_on_the_third_axis_is_refused(cine, tmp_path, capsys):
    """An (x, y, t, z) file was fitted as space (EF 66 %, GCS -42 %), though read_cine said it is refused."""
    d, _ = cine
    img = nib.load(d / "sax.nii.gz")
    data = np.swapaxes(np.asarray(img.dataobj), 2, 3)  # (x, y, 6 frames, 8 slices): 8 "frames" of 6 "slices"
    bad = nib.Nifti1Image(data, img.affine, header=img.header)
    bad.set_sform(img.affine, code=1)
    nib.save(bad, tmp_path / "xytz.nii.gz")
    _refused([tmp_path / "xytz.nii.gz"], capsys, tmp_path, "Is time the fourth axis of xytz.nii.gz")
    # the real cine this project measures keeps every frame's count within 0.89 of the largest
    assert FRAME_COUNT_RATIO <= 0.6


def test_an_empty_frame_is_found_before_any_fit(cine, tmp_path, capsys):
    """An all-zero frame in the middle was found only after fitting the frames before it."""
    _, frames = cine
    broken = list(frames)
    broken[3] = LabelVolume(np.zeros_like(frames[3].labels), frames[3].affine)
    write_cine(tmp_path / "broken.nii.gz", broken)
    rc, _, err = run(["cycle", tmp_path / "broken.nii.gz", "--myo", "2", "--cavity", "1", "--rv", "3",
                      "--out", tmp_path / "o"], capsys)  # not quiet: no frame may have been fitted
    assert rc == 2 and "broken.nii.gz: frame 3 has no myocardium (label 2) while its other frames do" in \
        one_line_error(err, "cycle")
    assert "frame 0 (1/6)" not in err and "o" not in entries(tmp_path)
    check_cycle_frames([read_cine(tmp_path / "broken.nii.gz")], [0, 1, 2, 4, 5], 2)  # fine without it


def test_frame_specs_are_refused_consistently_and_the_used_frames_are_said(cine, tmp_path, capsys):
    """--frames "" fitted everything silently, --frames 0:99 was clamped silently, --frames 99 refused."""
    d, _ = cine
    _refused([d / "sax.nii.gz", "--frames", ""], capsys, tmp_path, "--frames: empty")
    _refused([d / "sax.nii.gz", "--frames", "0:99"], capsys, tmp_path, "stop 99 is beyond the last frame")
    _refused([d / "sax.nii.gz", "--frames", "99"], capsys, tmp_path, "frame 99 does not exist")


@pytest.mark.parametrize("option, value, msg", [
    ("--volume-band", "0", "--volume-band: expected a band in per cent, above 0 and below 50, got 0"),
    ("--volume-band", "70", "--volume-band: expected a band in per cent"),
    ("--smoothness", "-1", "--smoothness: expected a weight >= 0"),
    ("--faces", "10", "--faces: expected an integer in [500, 20000], got 10"),
])
def test_errors_name_the_options_not_the_python_fields(cine, tmp_path, capsys, option, value, msg):
    """They named volume_band_pct, smoothness_weight, ... instead of the options."""
    d, _ = cine
    err = _refused([d / "sax.nii.gz", option, value], capsys, tmp_path, msg)
    assert "_pct" not in err and "_weight" not in err


def test_fit_errors_name_the_options_too(tmp_path, capsys):
    from _cli import SAMPLES

    for extra, msg in ((["--shift-sigma", "0"], "--shift-sigma: the prior's standard deviation must be a positive"),
                       (["--points", "5"], "--points: expected an integer"),
                       (["--seed", "-2"], "--seed: expected an integer in >= 0")):
        rc, _, err = run(["fit", SAMPLES["ed_sax"], *LABELS, *extra, "--out", tmp_path / "o"], capsys)
        assert rc == 2 and msg in one_line_error(err, "fit"), err
        assert "shift_sigma_mm" not in err and "max_points" not in err


@pytest.mark.slow
def test_a_cycle_whose_ed_cavity_is_the_smaller_is_refused_after_the_fit(cine, tmp_path, capsys):
    """ED and ES given in time order but the wrong way round in volume: SV would be negative."""
    d, _ = cine
    # frame 2 is the phantom's end-systole, frame 4 is filling again
    err = _refused([d / "sax.nii.gz", "--frames", "2,4", "--ed", "2", "--es", "4", *FAST, "--no-joint"], capsys,
                   tmp_path, "end-diastole holds the larger")
    assert "at the end-diastole frame 2" in err
    rc, out, err = run(["cycle", d / "sax.nii.gz", "--frames", "0:6:2", "--myo", "2", "--cavity", "1", "--rv", "3",
                        *FAST, "--no-joint", "--out", tmp_path / "ok"], capsys)
    assert rc == 0, err
    assert "3 of 6 frames (0..4 step 2)" in err and "ED frame 0, ES frame 2" in out
