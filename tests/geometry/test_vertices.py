import igl
import numpy as np
import pytest

import _meshes
from meshrecon import geometry as G


def test_dual_areas_sum_to_surface_area(smooth_mesh):
    V, F = smooth_mesh
    total = G.face_areas(V, F).sum()
    np.testing.assert_allclose(G.barycentric_areas(V, F).sum(), total, rtol=1e-12)
    np.testing.assert_allclose(G.mixed_voronoi_areas(V, F).sum(), total, rtol=1e-12)


@pytest.mark.parametrize("mesh", ["bumpy", "squashed"])
def test_mixed_voronoi_matches_libigl(mesh):
    V, F = _meshes.bumpy_sphere() if mesh == "bumpy" else _meshes.squashed_icosahedron()
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_VORONOI).diagonal()
    np.testing.assert_allclose(G.mixed_voronoi_areas(V, F), M, rtol=1e-12, atol=1e-15)


def test_barycentric_matches_libigl():
    V, F = _meshes.bumpy_sphere()
    M = igl.massmatrix(V, F, igl.MASSMATRIX_TYPE_BARYCENTRIC).diagonal()
    np.testing.assert_allclose(G.barycentric_areas(V, F), M, rtol=1e-12)


def test_vertex_normals_on_sphere_are_radial():
    V, F = _meshes.icosphere(3)
    n = G.vertex_normals(V, F)
    assert np.min(np.sum(n * V, axis=1)) > 0.9999
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, rtol=1e-14)


def test_vertex_area_vectors_sum_to_zero_on_closed_mesh(smooth_mesh):
    V, F = smooth_mesh
    m = G.vertex_area_vectors(V, F)
    assert np.abs(m.sum(axis=0)).max() < 1e-12 * np.abs(m).sum()


def test_unreferenced_vertex_has_no_normal():
    V, F = _meshes.tetrahedron()
    V = np.vstack([V, [5.0, 5, 5]])
    with pytest.raises(ValueError, match="vertex 4"):
        G.vertex_normals(V, F)


def test_voronoi_refuses_degenerate_face():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    with pytest.raises(ValueError, match="degenerate"):
        G.mixed_voronoi_areas(V, np.array([[0, 1, 2]]))
