"""Cine (4-D) label files: round trip, time step, the forms of input, and what is refused."""

import nibabel as nib
import numpy as np
import pytest

from meshrecon.io.cine import read_cine, read_cine_inputs, select_frames, write_cine
from meshrecon.io.volumes import read_labels, write_labels
from meshrecon.lv.phantoms import cardiac_cycle, cine_lax, cine_stack


@pytest.fixture(scope="module")
def cycle(ed):
    return cardiac_cycle(ed, 4)


def test_round_trip_frames_affine_and_time_step(tmp_path, cycle):
    frames = cine_stack(cycle, n_slices=4)
    p = tmp_path / "sax.nii.gz"
    write_cine(p, frames, time_step_ms=35.0)
    img = nib.load(p)
    assert img.shape == frames[0].shape + (4,)  # time is the fourth axis
    back = read_cine(p)
    assert len(back) == 4 and back.time_step_ms == pytest.approx(35.0)
    for a, b in zip(frames, back):
        np.testing.assert_array_equal(a.labels, b.labels)
        np.testing.assert_allclose(a.affine, b.affine, atol=1e-5)
    assert not np.array_equal(back[0].labels, back[2].labels)  # the heart moves, the planes do not
    with pytest.raises(ValueError, match="4-D with one time point.*meshrecon cycle"):
        read_labels(p)  # the single-frame reader points to the cine one


def test_views_and_per_frame_files(tmp_path, cycle):
    sax, lax = cine_stack(cycle, n_slices=4), cine_lax(cycle, "4ch")
    write_cine(tmp_path / "sax.nii.gz", sax)
    write_cine(tmp_path / "lax.nii.gz", lax)
    views = read_cine_inputs([tmp_path / "sax.nii.gz", tmp_path / "lax.nii.gz"])
    assert [len(v) for v in views] == [4, 4] and views[1][0].shape[2] == 1
    paths = []
    for k, f in enumerate(sax):
        paths.append(tmp_path / f"sax_{k}.nii.gz")
        write_labels(paths[-1], f.labels, f.affine)
    one = read_cine_inputs(paths)
    assert len(one) == 1 and len(one[0]) == 4
    np.testing.assert_array_equal(one[0][3].labels, sax[3].labels)


def test_mismatches_are_refused(tmp_path, cycle):
    write_cine(tmp_path / "sax.nii.gz", cine_stack(cycle, n_slices=4))
    write_cine(tmp_path / "lax3.nii.gz", cine_lax(cycle[:3], "4ch"))
    with pytest.raises(ValueError, match="same number of frames; found sax.nii.gz 4, lax3.nii.gz 3"):
        read_cine_inputs([tmp_path / "sax.nii.gz", tmp_path / "lax3.nii.gz"])
    a, b = cine_stack(cycle, n_slices=4)[0], cine_lax(cycle, "4ch")[0]
    write_labels(tmp_path / "a.nii.gz", a.labels, a.affine)
    write_labels(tmp_path / "b.nii.gz", b.labels, b.affine)
    with pytest.raises(ValueError, match="b.nii.gz: its affine or shape differs from a.nii.gz's"):
        read_cine_inputs([tmp_path / "a.nii.gz", tmp_path / "b.nii.gz"])
    five = np.zeros((8, 8, 3, 1, 4), np.uint8)
    nib.save(nib.Nifti1Image(five, np.eye(4)), tmp_path / "five.nii.gz")
    with pytest.raises(ValueError, match=r"five.nii.gz: expected a 4-D label file \(x, y, z, t\).*fifth axis"):
        read_cine(tmp_path / "five.nii.gz")
    with pytest.raises(ValueError, match="frames: frame 1 has another shape or affine"):
        write_cine(tmp_path / "bad.nii.gz", [a, b])
    assert not (tmp_path / "bad.nii.gz").exists()


def test_frame_selection():
    assert select_frames(50, "0:50:2") == list(range(0, 50, 2))
    assert select_frames(10, None) == list(range(10)) and select_frames(10, "1,4,9") == [1, 4, 9]
    assert select_frames(10, "::3") == [0, 3, 6, 9]
    assert select_frames(10, "0:10") == list(range(10)) and select_frames(10, " 2: ") == list(range(2, 10))
    # a stop beyond the last frame is refused like a listed frame beyond it (it was clamped), an
    # empty spec is refused (it meant "all")
    for spec, msg in (("0:99", "stop 99 is beyond the last frame; the inputs have frames 0..9"),
                      ("99", "frame 99 does not exist"),
                      ("12:", "frame 12 does not exist"), ("", "--frames: empty"), ("  ", "--frames: empty"),
                      ("-3:", "negative start -3"), ("0:8:0", "the step must be positive"),
                      ("a:b", "expected start:stop:step"), ("3", "selects 1 frame"),
                      ("4,2", "increasing time order"), ("1:2:3:4", "expected start:stop:step"),
                      ("12,13", "frame 12 does not exist; the inputs have frames 0..9")):
        if msg is None:
            assert select_frames(10, spec) == list(range(10))
        else:
            with pytest.raises(ValueError, match=msg):
                select_frames(10, spec)


def test_reader_and_writer_refusals(tmp_path, cycle):
    frames = cine_stack(cycle, n_slices=4)
    np.save(tmp_path / "labels.npy", np.zeros((4, 4, 2, 3), np.uint8))
    with pytest.raises(ValueError, match="cine inputs are NIfTI files"):
        read_cine(tmp_path / "labels.npy")
    with pytest.raises(FileNotFoundError, match="no such label file"):
        read_cine(tmp_path / "missing.nii.gz")
    nib.save(nib.Nifti1Image(np.zeros((4, 4, 2, 0), np.uint8), np.eye(4)), tmp_path / "empty.nii.gz")
    with pytest.raises(ValueError, match=r"empty.nii.gz: expected a 4-D label file .* got shape \(0,\)"):  # nibabel's view of it
        read_cine(tmp_path / "empty.nii.gz")
    with pytest.raises(ValueError, match="expected a .nii or .nii.gz file name"):
        write_cine(tmp_path / "sax.npy", frames)
    with pytest.raises(ValueError, match="frames: expected at least one frame"):
        write_cine(tmp_path / "none.nii.gz", [])
    with pytest.raises(ValueError, match="INPUT: expected at least one label file"):
        read_cine_inputs([])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.nii.gz", "labels.npy"]
