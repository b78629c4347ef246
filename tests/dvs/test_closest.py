"""Closest points on a mesh (libigl), pair by pair on triangles, and the scatter of their gradients."""

import numpy as np

import _meshes
from meshrecon.dvs.closest import closest_on_triangles, closest_points, scatter_barycentric, signed_closest_points
from meshrecon.testing import check_vjp


def _brute_closest(P, A, B, C, n=60):
    """The closest of a dense barycentric grid on each triangle (a reference to within its spacing)."""
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    out = []
    for p, a, b, c in zip(P, A, B, C):
        Q = a + u[:, None] * (b - a) + v[:, None] * (c - a)
        out.append(Q[np.argmin(np.linalg.norm(Q - p, axis=1))])
    return np.array(out)


def test_pair_by_pair_closest_points_in_every_region(rng):
    """Points near vertices, edges and interiors of random triangles: the region construction agrees with a
    dense search, and its barycentric weights rebuild the point."""
    A, B, C = (rng.normal(size=(300, 3)) for _ in range(3))
    P = (A + B + C) / 3 + rng.normal(scale=2.0, size=(300, 3))  # far enough out to land in every region
    Q, bary = closest_on_triangles(P, A, B, C)
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1.0)
    assert np.allclose(bary[:, :1] * A + bary[:, 1:2] * B + bary[:, 2:] * C, Q)
    ref = _brute_closest(P, A, B, C)
    d, d_ref = np.linalg.norm(P - Q, axis=1), np.linalg.norm(P - ref, axis=1)
    assert np.all(d <= d_ref + 1e-12) and np.all(d >= d_ref - 0.05)  # never farther; within the grid's spacing
    assert (np.sum(bary < 1e-12, axis=1) == 2).any() and (np.sum(bary < 1e-12, axis=1) == 1).any()  # vertices, edges


def test_mesh_closest_points_agree_with_the_pairs_and_the_sign_with_the_sphere():
    S, SF = _meshes.icosphere(3, radius=10.0)
    rng = np.random.default_rng(2)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    r = rng.uniform(5.0, 15.0, 200)
    P = dirs * r[:, None]
    cp = closest_points(P, S, SF)
    assert np.allclose(np.linalg.norm(P - cp.points, axis=1), cp.distance)
    Q, _ = closest_on_triangles(P, *(S[cp.corners[:, k]] for k in range(3)))
    assert np.allclose(Q, cp.points, atol=1e-9)
    assert np.allclose(np.einsum("nc,nck->nk", cp.bary, S[cp.corners]), cp.points, atol=1e-9)
    cps, inside = signed_closest_points(P, S, SF)
    assert np.allclose(cps.distance, cp.distance)
    assert np.array_equal(inside, r < 9.9) or np.array_equal(inside[np.abs(r - 10) > 0.2], (r < 10)[np.abs(r - 10) > 0.2])
    u = cp.directions(P)
    assert np.allclose(np.linalg.norm(u, axis=1), 1.0)


def test_scatter_barycentric_is_the_adjoint_of_barycentric_interpolation(template_small, rng):
    t = template_small
    P = t.V[::5] + rng.normal(0.0, 2.0, t.V[::5].shape)
    cp = closest_points(P, t.V, t.F)

    def interpolate(V):  # the closest points as a function of the vertices, faces and weights held
        return np.einsum("nc,nck->nk", cp.bary, V[cp.corners])

    check_vjp(interpolate, lambda V, G: scatter_barycentric(cp, G, V.shape[0]), t.V, name="scatter_barycentric",
              full=False).raise_if_failed()
