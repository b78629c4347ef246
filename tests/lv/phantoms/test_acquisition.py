"""What a scanner gives of a phantom: stacks, long-axis slices, shifts, noise."""

import numpy as np
import pytest

from meshrecon.lv.phantoms import LABELS, lax_slice, sax_stack
from meshrecon.dvs.sampling import slice_axis


def test_sax_stack_is_sparse_oblique_and_perpendicular_to_the_long_axis(ed):
    s = sax_stack(ed, n_slices=5, slice_spacing=16.0)
    assert s.shape[2] == 5 and slice_axis(s) == 2
    np.testing.assert_allclose(s.spacing, [1.5, 1.5, 16.0])
    normal = s.affine[:3, 2] / 16.0
    assert 0.99 < abs(normal @ ed.long_axis) < 0.9999  # tilted a few degrees
    assert abs(normal @ np.array([0, 0, 1.0])) < 0.95  # oblique in the scanner
    for k in range(5):
        assert (s.labels[:, :, k] == LABELS["myocardium"]).any()


def test_long_axis_slices_contain_the_apex(ed):
    for view in ("4ch", "2ch"):
        lax = lax_slice(ed, view)
        assert lax.shape[2] == 1
        P = lax.voxel_centres(lax.labels == LABELS["myocardium"])
        along = (P - ed.centre) @ ed.long_axis
        assert along.min() < -(ed.base_height + ed.epi[2]) + 3
        assert abs(lax.affine[:3, 2] @ ed.long_axis) < 1e-9
    with pytest.raises(ValueError, match="view: expected one of .4ch., .2ch., .3ch."):
        lax_slice(ed, "5ch")


def test_breath_hold_shifts_and_label_noise_change_the_labels(ed):
    clean = sax_stack(ed)
    shifted = sax_stack(ed, shift_mm=4.0, seed=2)
    noisy = sax_stack(ed, noise=0.3, seed=2)
    np.testing.assert_array_equal(clean.affine, shifted.affine)  # the header does not know
    assert (clean.labels != shifted.labels).mean() > 0.005
    changed = (clean.labels != noisy.labels).mean()
    assert 0.001 < changed < 0.05
