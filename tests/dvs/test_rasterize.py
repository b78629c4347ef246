import numpy as np
import pytest

import _meshes
from meshrecon.dvs.rasterize import inside_mask, mesh_labels


def test_sphere_rasterizes_to_its_volume():
    V, F = _meshes.icosphere(4, radius=20.0)
    A = np.diag([1.0, 1.0, 1.0, 1.0])
    A[:3, 3] = -24.5
    vol = mesh_labels([(V, F, 3)], A, (50, 50, 50))
    assert set(np.unique(vol.labels)) == {0, 3}
    assert (vol.labels == 3).sum() == pytest.approx(4 / 3 * np.pi * 20**3, rel=0.01)


def test_later_meshes_paint_over_earlier(template_small):
    V, F = _meshes.icosphere(3, radius=10.0)
    A = np.eye(4)
    A[:3, 3] = -12.0
    vol = mesh_labels([(V * 2, F, 1), (V, F, 2)], A, (25, 25, 25))
    assert vol.labels[12, 12, 12] == 2 and vol.labels[12, 12, 1] == 1 and vol.labels[0, 0, 0] == 0


def test_inside_mask_exact_and_fast_agree():
    V, F = _meshes.bumpy_sphere(3)
    P = np.random.default_rng(0).uniform(-1.2, 1.2, (500, 3))
    np.testing.assert_array_equal(inside_mask(V, F, P), inside_mask(V, F, P, fast=False))
    assert inside_mask(V, F, np.zeros((0, 3))).shape == (0,)


def test_bad_shape():
    V, F = _meshes.tetrahedron()
    with pytest.raises(ValueError, match="shape"):
        mesh_labels([(V, F, 1)], np.eye(4), (3, 0, 3))


def test_inside_mask_of_a_closed_mesh_by_its_pseudonormals(template_2000):
    """``closed=True`` (one AABB search) agrees with the winding number on a closed, oriented template."""
    from meshrecon.dvs.rasterize import inside_mask

    t = template_2000
    P = np.random.default_rng(4).uniform(t.V.min(0) - 5, t.V.max(0) + 5, (20000, 3))
    a = inside_mask(t.V, t.F, P)
    b = inside_mask(t.V, t.F, P, closed=True)
    assert a.any() and not a.all()
    np.testing.assert_array_equal(a, b)
