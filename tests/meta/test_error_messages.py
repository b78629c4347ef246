"""Cause F of the hostile trial: messages that name the real problem, in the command line's terms."""

import numpy as np

from _cli import LABELS, entries, one_line_error, run


def test_a_folder_given_as_input(tmp_path, capsys):
    d = tmp_path / "x.nii.gz"
    d.mkdir()
    rc, out, err = run(["fit", d, *LABELS, "--out", tmp_path / "o"], capsys)
    assert rc == 2
    line = one_line_error(err, "fit")
    assert "x.nii.gz: is a folder, not a label file" in line and "no such" not in line
    assert entries(tmp_path) == ["x.nii.gz"]


def test_npy_input_gets_a_command_line_hint(tmp_path, capsys):
    p = tmp_path / "labels.npy"
    np.save(p, np.zeros((4, 4, 4), np.uint8))
    for argv in (["fit", p, *LABELS, "--out", tmp_path / "o"], ["baseline", "mc", p, "--myo", "2",
                                                                "--out", tmp_path / "m.ply"]):
        rc, out, err = run(argv, capsys)
        assert rc == 2
        line = one_line_error(err, argv[0])
        assert "carries no voxel size or orientation" in line and "NIfTI" in line
        assert "pass spacing= (mm) or affine=" not in line
    assert entries(tmp_path) == ["labels.npy"]
