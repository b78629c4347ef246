"""Gradient checks for every VJP in meshrecon.geometry, at coordinate scales 0.01, 1, 100."""

import numpy as np
import pytest

import _meshes
from meshrecon import geometry as G
from meshrecon.testing import check_gradient, check_vjp

VJP_MAPS = [
    "face_area_vectors",
    "face_areas",
    "face_normals",
    "face_centroids",
    "vertex_normals",
    "barycentric_areas",
    "mixed_voronoi_areas",
    "triangle_angles",
    "edge_lengths",
]


def _check_map(name, V, F, **kw):
    fwd, vjp = getattr(G, name), getattr(G, name + "_vjp")
    return check_vjp(lambda x: fwd(x, F), lambda x, w: vjp(x, F, w), V, name=name, **kw)


@pytest.mark.parametrize("name", VJP_MAPS)
def test_vjp_directional_and_taylor(name, smooth_mesh, scale):
    V, F = smooth_mesh
    rep = _check_map(name, V * scale, F, full=False)
    rep.raise_if_failed()
    assert rep.max_rel_error <= 1e-6
    if not rep.taylor_linear:
        assert rep.taylor_slope >= 1.8


@pytest.mark.parametrize("name", VJP_MAPS)
def test_vjp_per_coordinate_small_mesh(name, scale):
    V, F = _meshes.bumpy_sphere(level=0, seed=3, amplitude=0.1)
    rep = _check_map(name, V * scale, F, full=True)
    rep.raise_if_failed()
    assert rep.coordinate_max_rel_error <= 1e-6


def test_voronoi_vjp_on_obtuse_triangles(scale):
    V, F = _meshes.squashed_icosahedron()
    theta = np.degrees(G.triangle_angles(V, F))
    assert np.any(theta > 90) and np.min(np.abs(theta - 90)) > 5  # obtuse branch, away from the kink
    rep = _check_map("mixed_voronoi_areas", V * scale, F, full=True)
    rep.raise_if_failed()


def test_volume_gradient(smooth_mesh, scale):
    V, F = smooth_mesh
    rep = check_gradient(lambda x: (G.enclosed_volume(x, F), G.enclosed_volume_vjp(x, F)), V * scale)
    rep.raise_if_failed()
    assert rep.taylor_slope >= 1.8


def test_volume_gradient_per_coordinate_and_weight():
    V, F = _meshes.bumpy_sphere(level=0)
    rep = check_gradient(lambda x: (3.0 * G.enclosed_volume(x, F), G.enclosed_volume_vjp(x, F, 3.0)), V, full=True)
    rep.raise_if_failed()


def test_wrong_vjp_fails_the_checker(smooth_mesh):
    V, F = smooth_mesh
    rep = check_vjp(lambda x: G.face_areas(x, F), lambda x, w: 1.01 * G.face_areas_vjp(x, F, w), V)
    assert not rep.passed
    assert rep.max_rel_error > 1e-3


def _double_areas(V, F):
    X = V[F]
    return np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)


@pytest.mark.parametrize("name,forward,vjp", [
    ("corner_dots", lambda V, F: __import__("meshrecon.geometry.angles", fromlist=["x"]).corner_dots(V, F),
     lambda V, F, g: __import__("meshrecon.geometry.angles", fromlist=["x"]).corner_dots_vjp(V, F, g)),
    ("double_areas", _double_areas,
     lambda V, F, g: __import__("meshrecon.geometry.angles", fromlist=["x"]).double_areas_vjp(V, F, g)),
    ("area_vectors (private)", G.face_area_vectors,
     lambda V, F, g: __import__("meshrecon.geometry.faces", fromlist=["x"])._area_vectors_vjp(V, F, g)),
], ids=["corner_dots", "double_areas", "area_vectors"])
def test_helper_vjps_checked_directly(name, forward, vjp, scale):
    """VJPs that were checked only through their callers, now checked on their own."""
    V, F = _meshes.bumpy_sphere(level=1, seed=2, amplitude=0.1)
    check_vjp(lambda x: forward(x, F), lambda x, w: vjp(x, F, w), V * scale, name=name, full=True).raise_if_failed()
