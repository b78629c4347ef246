"""What the readers and the output checks do with hostile paths and files: special files, symlinks,
headers announcing huge grids, folders nothing can be written in, inputs without orientation."""

import gzip
import os

import nibabel as nib
import numpy as np
import pytest

from meshrecon.io.cine import read_cine
from meshrecon.outputs.fit import _write_corrected
from meshrecon.io.volumes import MAX_VOXELS, read_labels, write_labels

from _cli import LABELS, SAMPLES, entries, mk, one_line_error, run


def _special_inputs(tmp_path):
    fifo = tmp_path / "pipe.nii.gz"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.nii.gz"
    os.symlink(loop, loop)
    dangling = tmp_path / "gone.nii.gz"
    os.symlink(tmp_path / "nowhere.nii.gz", dangling)
    return [("/dev/zero", "is a character device, not a regular file"),
            (fifo, "is a FIFO (named pipe), not a regular file"),
            (loop, "is a symlink loop, not a label file"),
            (dangling, "is a symlink to"), (tmp_path / "missing.nii.gz", "no such label file")]


@pytest.mark.parametrize("command", ["fit", "cycle"])
def test_special_files_as_input_are_named_for_what_they_are(tmp_path, capsys, command):
    """/dev/zero, a FIFO, a symlink loop: each said for what it is (they were all 'no such label file')."""
    for path, msg in _special_inputs(tmp_path):
        rc, _, err = run([command, path, *LABELS, "--out", tmp_path / "o"], capsys)
        assert rc == 2 and msg in one_line_error(err, command), (path, err)
    assert "o" not in entries(tmp_path)
    with pytest.raises(ValueError, match="FIFO"):
        read_cine(tmp_path / "pipe.nii.gz")


def _header_only_gz(path, shape):
    """A small ``.nii.gz`` whose header announces ``shape`` (its data would decompress to GBs)."""
    img = nib.Nifti1Image(np.zeros((2, 2, 2), np.uint8), np.eye(4))
    img.header.set_data_shape(shape)
    img.set_sform(np.eye(4), code=1)
    raw = img.header.binaryblock + b"\0" * 4 + b"\0" * 64  # header, extension flag, a little data
    path.write_bytes(gzip.compress(raw))
    return path


def test_a_header_announcing_a_huge_grid_is_refused_before_reading(tmp_path, capsys, monkeypatch):
    """An all-zero 2000^3 volume compresses to a few MB and decompressed to > 9 GB resident."""
    big = _header_only_gz(tmp_path / "huge.nii.gz", (2000, 2000, 2000))
    msg = r"huge.nii.gz: its header announces a grid of 2000 x 2000 x 2000 = 8,000,000,000 voxels, more than the limit"
    with pytest.raises(ValueError, match=msg):
        read_labels(big)
    with pytest.raises(ValueError, match="MESHRECON_MAX_VOXELS"):
        read_cine(_header_only_gz(tmp_path / "huge4d.nii.gz", (1000, 1000, 100, 50)))
    rc, _, err = run(["fit", big, *LABELS, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "set MESHRECON_MAX_VOXELS to read it anyway" in one_line_error(err, "fit")
    assert MAX_VOXELS >= 512**3  # a large CT volume reads
    # the limit is overridable, both ways
    monkeypatch.setenv("MESHRECON_MAX_VOXELS", "1000")
    with pytest.raises(ValueError, match="more than the limit of 1,000"):
        read_labels(SAMPLES["ed_sax"])
    np.save(tmp_path / "a.npy", np.zeros((20, 20, 20), np.uint8))
    with pytest.raises(ValueError, match="a.npy: its header announces a grid of 20 x 20 x 20"):
        read_labels(tmp_path / "a.npy", spacing=(1, 1, 1))
    monkeypatch.setenv("MESHRECON_MAX_VOXELS", "lots")
    with pytest.raises(ValueError, match="MESHRECON_MAX_VOXELS: expected a positive number of voxels, got 'lots'"):
        read_labels(SAMPLES["ed_sax"])
    monkeypatch.delenv("MESHRECON_MAX_VOXELS")
    assert read_labels(SAMPLES["ed_sax"]).labels.size > 1000


def test_a_corrected_copy_keeps_the_inputs_orientation_codes(tmp_path):
    """--write-corrected wrote code 1 on a file without sform/qform; the copy was then combined
    with long-axis images as if it had an orientation (Dice 0.109)."""
    def no_orientation(d, A):
        def header(img):
            img.set_sform(None, code=0)
            img.set_qform(None, code=0)
        return d, A, header

    def aligned(d, A):
        def header(img):
            img.set_sform(A, code=2)
            img.set_qform(A, code=1)
        return d, A, header

    for change, codes, source in ((no_orientation, (0, 0), "pixdim"), (aligned, (2, 1), "sform")):
        vol = read_labels(mk(tmp_path / "in.nii.gz", change))
        assert vol.xform_codes == codes and vol.affine_source == source
        (tmp_path / "c").mkdir()
        names = _write_corrected([vol], {(0, 1): np.array([2.0, 0.0, 0.0])}, str(tmp_path / "c"))
        hdr = nib.load(tmp_path / "c" / names[0]).header
        assert (int(hdr["sform_code"]), int(hdr["qform_code"])) == codes
        back = read_labels(tmp_path / "c" / names[0])
        assert back.affine_source == source and back.xform_codes == codes
        np.testing.assert_allclose(back.affine, vol.affine, atol=1e-5)
        for p in (tmp_path / "c").iterdir():
            p.unlink()
        (tmp_path / "c").rmdir()
    write_labels(tmp_path / "plain.nii.gz", np.ones((3, 3, 3), np.uint8), np.eye(4))
    assert read_labels(tmp_path / "plain.nii.gz").xform_codes == (1, 1)  # new files: scanner coordinates


@pytest.mark.slow
def test_write_corrected_without_orientation_cannot_be_combined_later(tmp_path, capsys):
    """End to end: the corrected copy of an unoriented stack is refused beside a long-axis image."""
    def no_orientation(d, A):
        def header(img):
            img.set_sform(None, code=0)
            img.set_qform(None, code=0)
        return d, A, header

    sax = mk(tmp_path / "sax.nii.gz", no_orientation)
    rc, _, err = run(["fit", sax, *LABELS, "--shifts", "inplane", "--write-corrected", "--faces", "800", "--modes", "25",
                      "--out", tmp_path / "fit"], capsys)
    assert rc == 0, err
    corrected = tmp_path / "fit" / "corrected" / "sax.nii.gz"
    hdr = nib.load(corrected).header
    assert (int(hdr["sform_code"]), int(hdr["qform_code"])) == (0, 0)
    rc, _, err = run(["fit", corrected, SAMPLES["ed_lax_4ch"], *LABELS, "--out", tmp_path / "o"], capsys)
    assert rc == 2 and "has neither sform nor qform" in one_line_error(err, "fit")


def test_a_unicode_file_name_draws_without_a_font_warning(tmp_path, capsys):
    """A file name in a script the plotting font lacks leaked matplotlib's glyph warning (with its
    source path) to stderr; with warnings as errors here, that warning would fail the fit."""
    import shutil

    from meshrecon.lv.template import lv_template
    from meshrecon.viz.overlay import slice_overlay

    name = tmp_path / "心臓_sax_🫀.nii.gz"
    shutil.copy(SAMPLES["ed_sax"], name)
    vol = read_labels(name)
    t = lv_template(800)
    centre = vol.affine[:3, :3] @ (np.array(vol.shape) / 2) + vol.affine[:3, 3]
    slice_overlay(t.V * 0.5 + centre, t.F, [vol], str(tmp_path / "overlay.png"), title="心臓")
    assert (tmp_path / "overlay.png").read_bytes()[:4] == b"\x89PNG"
    assert "Glyph" not in capsys.readouterr().err
