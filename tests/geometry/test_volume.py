import numpy as np

import _meshes
from meshrecon import geometry as G


def test_unit_cube_volume_is_exact():
    V, F = _meshes.unit_cube()
    assert abs(G.enclosed_volume(V, F) - 1.0) < 1e-15


def test_volume_is_translation_invariant_and_sign_follows_orientation():
    V, F = _meshes.bumpy_sphere()
    v = G.enclosed_volume(V, F)
    np.testing.assert_allclose(G.enclosed_volume(V + [10.0, -3.0, 7.0], F), v, rtol=1e-12)
    np.testing.assert_allclose(G.enclosed_volume(V, F[:, ::-1]), -v, rtol=1e-12)


def test_sphere_and_ellipsoid_volumes_converge():
    V, F = _meshes.icosphere(4)
    assert abs(G.enclosed_volume(V, F) - 4 / 3 * np.pi) / (4 / 3 * np.pi) < 3e-3
    E = V * [3.0, 2.0, 1.0]
    assert abs(G.enclosed_volume(E, F) - 4 / 3 * np.pi * 6) / (8 * np.pi) < 3e-3


def test_volume_matches_eq9_face_form_on_closed_mesh():
    V, F = _meshes.bumpy_sphere()
    n = G.face_normals(V, F)
    eq9 = np.sum(np.sum(n * G.face_centroids(V, F), axis=1) * G.face_areas(V, F)) / 3.0
    np.testing.assert_allclose(G.enclosed_volume(V, F), eq9, rtol=1e-12)


def test_volume_gradient_is_a_third_of_vertex_area_vectors():
    V, F = _meshes.bumpy_sphere()
    np.testing.assert_allclose(G.enclosed_volume_vjp(V, F), G.vertex_area_vectors(V, F) / 3.0, atol=1e-14)
