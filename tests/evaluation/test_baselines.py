import numpy as np
import pytest

from meshrecon.evaluation.baselines import interpolate_mask, marching_cubes_mesh, mask_surface, taubin_smooth
from meshrecon.geometry import enclosed_volume
from meshrecon.io.volumes import LabelVolume
from meshrecon.evaluation.metrics import mesh_dice, mesh_quality
from meshrecon.lv.phantoms import dense_stack, sax_stack


def test_marching_cubes_of_a_dense_stack_recovers_the_volume(ed):
    d = dense_stack(ed, spacing=(1.5, 1.5, 1.5))
    V, F = marching_cubes_mesh(d, 1)  # the cavity: a closed blob
    assert enclosed_volume(V, F) / 1000 == pytest.approx(ed.cavity_volume_ml, rel=0.03)
    assert mesh_quality(V, F)["watertight"]
    assert mesh_dice(V, F, d, 1) > 0.95


def test_interpolation_of_a_sparse_stack_is_isotropic_and_in_world_mm(ed):
    s = sax_stack(ed, n_slices=5)
    mask, A = interpolate_mask(s, 2)
    assert mask.shape[:2] == s.shape[:2] and mask.shape[2] > 5 * 8
    np.testing.assert_allclose(np.linalg.norm(A[:3, :3], axis=0), [1.5, 1.5, 1.5], rtol=0.01)
    # the interpolated grid contains the original planes
    k = int(round(16.0 / np.linalg.norm(A[:3, 2])))
    np.testing.assert_array_equal(mask[:, :, k] > 0.5, s.labels[:, :, 1] == 2)


def test_sparse_marching_cubes_is_a_poor_staircase_that_smoothing_improves(ed):
    truth = dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    V, F = marching_cubes_mesh(sax_stack(ed, n_slices=5), 2)
    Vs, Fs = taubin_smooth(V, F)
    assert Vs.shape == V.shape and np.array_equal(Fs, F)
    d_mc, d_sm = mesh_dice(V, F, truth, 2), mesh_dice(Vs, Fs, truth, 2)
    assert 0.7 < d_mc < 0.92 and d_sm > d_mc  # smoothing improves the staircase
    assert mesh_quality(V, F)["genus"] != 0  # the open-ended tube of sparse MC
    assert enclosed_volume(V, F) > 0


def test_a_baseline_refuses_an_empty_or_flat_input_and_a_missing_label():
    with pytest.raises(ValueError, match="nothing is inside"):
        mask_surface(np.zeros((3, 3, 3)), np.eye(4))
    with pytest.raises(ValueError, match="3-D"):
        mask_surface(np.zeros((3, 3)), np.eye(4))
    with pytest.raises(ValueError, match="label 5 not present"):
        marching_cubes_mesh(LabelVolume(np.ones((3, 3, 3), int), np.eye(4)), 5)
