import numpy as np
import pytest

import _meshes
from meshrecon import geometry as G


def test_area_vectors_of_a_right_triangle():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0]])
    F = np.array([[0, 1, 2]])
    np.testing.assert_allclose(G.face_area_vectors(V, F), [[0, 0, 3.0]])
    np.testing.assert_allclose(G.face_areas(V, F), [3.0])
    np.testing.assert_allclose(G.face_normals(V, F), [[0, 0, 1.0]])
    np.testing.assert_allclose(G.face_centroids(V, F), [[2 / 3, 1.0, 0]])


def test_sphere_area_converges_to_4_pi():
    V, F = _meshes.icosphere(4, radius=2.0)
    assert abs(G.face_areas(V, F).sum() - 16 * np.pi) / (16 * np.pi) < 2e-3


def test_unit_normals_on_sphere_are_radial_and_outward():
    V, F = _meshes.icosphere(3)
    n = G.face_normals(V, F)
    c = G.face_centroids(V, F)
    cosang = np.sum(n * c / np.linalg.norm(c, axis=1)[:, None], axis=1)
    assert cosang.min() > 0.999


def test_degenerate_face_is_reported_for_normals():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 3], [0, 1, 2]])
    with pytest.raises(ValueError, match="degenerate.*face 1"):
        G.face_normals(V, F)
    with pytest.raises(ValueError, match="degenerate"):
        G.face_areas_vjp(V, F, np.ones(2))


def test_vjp_cotangent_shape_is_checked():
    V, F = _meshes.tetrahedron()
    with pytest.raises(ValueError, match=r"g: expected shape \(4, 3\)"):
        G.face_area_vectors_vjp(V, F, np.ones((3, 3)))


def test_scatter_corners_sums_per_vertex():
    F = np.array([[0, 1, 2], [2, 1, 3]])
    Gc = np.ones((2, 3, 3))
    out = G.scatter_corners(F, Gc, 5)
    np.testing.assert_allclose(out[:, 0], [1, 2, 2, 1, 0])
