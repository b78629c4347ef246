import gzip

import nibabel as nib
import numpy as np
import pytest

from meshrecon.io.volumes import read_label_volumes, read_labels, write_labels
from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix


def oblique_affine(spacing=(1.25, 1.25, 8.0), flip=True):
    R = rotation_matrix(quaternion_from_axis_angle([1.0, 2.0, 3.0], 0.9))
    A = np.eye(4)
    A[:3, :3] = R @ np.diag(spacing)
    if flip:
        A[:3, 0] *= -1  # negative determinant: a left-handed voxel grid
    A[:3, 3] = [-40.0, 12.5, 80.0]
    return A


@pytest.fixture
def labels(rng):
    L = rng.integers(0, 4, size=(12, 10, 6))
    L[L == 3] = 4  # values 0, 1, 2, 4
    return L


@pytest.mark.parametrize("ext", [".nii", ".nii.gz"])
def test_nifti_round_trip_with_oblique_left_handed_affine(tmp_path, labels, ext):
    A = oblique_affine()
    p = tmp_path / f"lab{ext}"
    write_labels(p, labels, A)
    v = read_labels(p)
    np.testing.assert_array_equal(v.labels, labels)
    np.testing.assert_allclose(v.affine, A, atol=1e-5)
    assert v.affine_source == "sform" and np.linalg.det(v.affine[:3, :3]) < 0
    np.testing.assert_allclose(v.spacing, [1.25, 1.25, 8.0], rtol=1e-6)
    # voxel centres agree with nibabel's own affine application
    ijk = np.argwhere(labels == 2)
    np.testing.assert_allclose(v.voxel_centres(labels == 2), nib.affines.apply_affine(nib.load(p).affine, ijk), atol=1e-4)
    np.testing.assert_allclose(v.world_to_voxel(v.voxel_to_world(ijk.astype(float))), ijk, atol=1e-9)
    lo, hi = v.world_bounds()
    assert np.all(lo <= v.voxel_centres().min(0) + 1e-9) and np.all(hi >= v.voxel_centres().max(0) - 1e-9)


def _save(path, data, affine, **hdr):
    img = nib.Nifti1Image(data, affine)
    for k, val in hdr.items():
        if k == "slope":
            img.header.set_slope_inter(val, 0.0)
        elif k == "units":
            img.header.set_xyzt_units(val, "sec")
        elif k == "codes":
            img.set_sform(affine, code=val[0])
            img.set_qform(affine, code=val[1])
    nib.save(img, str(path))


def test_scaled_header_labels_are_rounded_with_a_note(tmp_path, labels):
    p = tmp_path / "scaled.nii"
    _save(p, labels.astype(np.int16), np.eye(4), slope=0.9999)
    v = read_labels(p)
    np.testing.assert_array_equal(v.labels, labels)
    assert any("rounded" in n for n in v.notes)


def test_non_integer_labels_are_refused(tmp_path, labels):
    p = tmp_path / "image.nii.gz"
    _save(p, labels.astype(np.float32) * 0.7, np.eye(4))
    with pytest.raises(ValueError, match="image.nii.gz: labels must be integers.*tolerance"):
        read_labels(p)
    q = tmp_path / "nan.nii"
    d = labels.astype(np.float32)
    d[0, 0, 0] = np.nan
    _save(q, d, np.eye(4))
    with pytest.raises(ValueError, match="NaN"):
        read_labels(q)


def test_singleton_time_axis_is_squeezed_and_real_4d_refused(tmp_path, labels):
    p = tmp_path / "t1.nii"
    _save(p, labels[..., None].astype(np.uint8), np.eye(4))
    v = read_labels(p)
    assert v.shape == labels.shape and any("squeezed" in n for n in v.notes)
    q = tmp_path / "t2.nii"
    _save(q, np.stack([labels, labels], -1).astype(np.uint8), np.eye(4))
    with pytest.raises(ValueError, match="3-D label volume"):
        read_labels(q)


def test_qform_only_and_no_codes(tmp_path, labels):
    A = oblique_affine(flip=False)
    p = tmp_path / "q.nii"
    _save(p, labels.astype(np.uint8), A, codes=(0, 1))
    v = read_labels(p)
    assert v.affine_source == "qform"
    np.testing.assert_allclose(v.affine, A, atol=1e-5)
    q = tmp_path / "none.nii"
    _save(q, labels.astype(np.uint8), np.diag([2.0, 3.0, 4.0, 1.0]), codes=(0, 0))
    w = read_labels(q)
    assert w.affine_source == "pixdim" and any("no sform/qform" in n for n in w.notes)
    np.testing.assert_allclose(w.spacing, [2, 3, 4])


def test_metre_units_are_converted_to_mm(tmp_path, labels):
    p = tmp_path / "m.nii"
    _save(p, labels.astype(np.uint8), np.diag([0.00125, 0.00125, 0.008, 1.0]), units="meter")
    v = read_labels(p)
    np.testing.assert_allclose(v.spacing, [1.25, 1.25, 8.0])
    assert any("converted to mm" in n for n in v.notes)


def test_npy_needs_explicit_geometry(tmp_path, labels):
    p = tmp_path / "lab.npy"
    np.save(p, labels)
    with pytest.raises(ValueError, match="carry no geometry"):
        read_labels(p)
    v = read_labels(p, spacing=[1.0, 1.0, 2.0])
    np.testing.assert_allclose(v.affine, np.diag([1.0, 1.0, 2.0, 1.0]))
    A = oblique_affine()
    np.testing.assert_allclose(read_labels(p, affine=A).affine, A)
    with pytest.raises(ValueError, match="positive voxel sizes"):
        read_labels(p, spacing=[1.0, 0.0, 2.0])
    with pytest.raises(ValueError, match="singular"):
        read_labels(p, affine=np.diag([1.0, 0, 1, 1]))
    with pytest.raises(ValueError, match="last row"):
        read_labels(p, affine=np.ones((4, 4)))
    with pytest.raises(ValueError, match="carry their own affine"):
        write_labels(tmp_path / "x.nii", labels, np.eye(4)) or read_labels(tmp_path / "x.nii", spacing=[1, 1, 1])


def test_two_d_slice_becomes_one_slice_volume(tmp_path, labels):
    p = tmp_path / "slice.npy"
    np.save(p, labels[:, :, 0])
    v = read_labels(p, spacing=[1.5, 1.5, 8.0])
    assert v.shape == (12, 10, 1)


def test_several_files_in_one_world_frame(tmp_path, labels):
    a, b = tmp_path / "sax.nii.gz", tmp_path / "lax.nii.gz"
    write_labels(a, labels, oblique_affine())
    write_labels(b, labels[:, :, :1], oblique_affine(flip=False))
    vols = read_label_volumes([a, b])
    assert [v.name for v in vols] == ["sax.nii.gz", "lax.nii.gz"]
    with pytest.raises(ValueError, match="at least one"):
        read_label_volumes([])


def test_unreadable_and_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_labels(tmp_path / "absent.nii.gz")
    p = tmp_path / "junk.nii.gz"
    p.write_bytes(gzip.compress(b"junk" * 10))
    with pytest.raises(ValueError, match="junk.nii.gz: not a readable NIfTI"):
        read_labels(p)
    q = tmp_path / "lab.mha"
    q.write_bytes(b"x")
    with pytest.raises(ValueError, match="unsupported label format"):
        read_labels(q)
    r = tmp_path / "bad.npy"
    r.write_bytes(b"not numpy")
    with pytest.raises(ValueError, match="not a readable .npy"):
        read_labels(r, spacing=[1, 1, 1])


def test_write_validates(tmp_path, labels):
    with pytest.raises(TypeError, match="integer array"):
        write_labels(tmp_path / "f.nii", labels.astype(float), np.eye(4))
    with pytest.raises(ValueError, match="3-D"):
        write_labels(tmp_path / "f.nii", labels[0], np.eye(4))
    with pytest.raises(ValueError, match=".nii"):
        write_labels(tmp_path / "f.mha", labels, np.eye(4))
    assert list(tmp_path.iterdir()) == []
