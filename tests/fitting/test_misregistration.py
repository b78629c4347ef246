"""Synthetic breath-hold misregistration of a real stack: whole pixels, exact, seeded, checked."""

import numpy as np
import pytest

from meshrecon.fitting.misregistration import random_slice_shifts, shift_slices
from meshrecon.io.volumes import read_labels

from _real import REAL


@pytest.fixture(scope="module")
def stack():
    return read_labels(REAL / "ukbb" / "ED_10mm" / "input.nii.gz")


def test_shifts_are_whole_pixels_of_the_asked_size_and_seeded(stack):
    a = random_slice_shifts(stack, 2.0, seed=4)
    b = random_slice_shifts(stack, 2.0, seed=4)
    assert sorted(a) == list(range(stack.shape[2]))
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        pix = np.linalg.lstsq(stack.affine[:3, :2], a[k], rcond=None)[0]
        np.testing.assert_allclose(pix, np.round(pix), atol=1e-9)
        assert abs(a[k] @ stack.affine[:3, 2]) < 1e-9  # in the slice's plane
    rms = np.sqrt(np.mean([d @ d for d in random_slice_shifts(stack, 2.0, seed=0).values()]))
    assert 1.0 < rms < 3.0


def test_moved_content_moves_back_exactly(stack):
    true = random_slice_shifts(stack, 3.0, seed=1)
    moved = shift_slices(stack, true)
    k = max(true, key=lambda kk: np.linalg.norm(true[kk]))
    assert np.linalg.norm(true[k]) > 1.0 and not np.array_equal(moved.labels[:, :, k], stack.labels[:, :, k])
    np.testing.assert_array_equal(moved.affine, stack.affine)  # the header still says where the slice should be
    # the centroid of the myocardium moves by the shift
    def centroid(vol):
        ij = np.argwhere(vol.labels[:, :, k] == 2).astype(float)
        return vol.voxel_to_world(np.column_stack([ij, np.full(len(ij), k)])).mean(axis=0)

    c0, c1 = centroid(stack), centroid(moved)
    np.testing.assert_allclose(c1 - c0, true[k], atol=1e-6)
    back = shift_slices(moved, {kk: -d for kk, d in true.items()})
    inner = (slice(10, -10), slice(10, -10))  # away from the border content may leave through
    np.testing.assert_array_equal(back.labels[inner], stack.labels[inner])


def test_bad_requests_name_themselves(stack):
    with pytest.raises(ValueError, match="shifts: slice 99 is not in input.nii.gz"):
        shift_slices(stack, {99: np.zeros(3)})
    with pytest.raises(ValueError, match="shifts: slice 0: expected a finite world shift"):
        shift_slices(stack, {0: np.array([np.nan, 0.0, 0.0])})
    with pytest.raises(ValueError, match="rms_mm"):
        random_slice_shifts(stack, -1.0)
