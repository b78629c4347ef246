"""Closest points on a triangle mesh (libigl AABB) and the scatter their gradients need.

Several terms are distances to a surface: the signed-distance occupancy, wall thickness,
Chamfer. They share one derivative: the closest point ``c = sum_i b_i x_i`` is a
minimiser, so (envelope theorem) a gradient ``G`` with respect to ``c`` reaches the closest
face's vertices as ``b_i G``, whichever feature (face, edge, vertex) is closest.
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np

__all__ = ["ClosestPoints", "closest_points", "signed_closest_points", "closest_on_triangles", "scatter_barycentric"]


@dataclass(frozen=True)
class ClosestPoints:
    """Closest points of query points on a mesh.

    Attributes
    ----------
    distance : (N,) unsigned distance
    points : (N, 3) closest points
    corners : (N, 3) vertex indices of the closest face
    bary : (N, 3) barycentric coordinates of the closest point in that face
    """

    distance: np.ndarray
    points: np.ndarray
    corners: np.ndarray
    bary: np.ndarray

    def directions(self, P) -> np.ndarray:
        """Unit vectors from the closest points to ``P`` (zero where they coincide)."""
        d = self.distance[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(d > 0, (np.asarray(P) - self.points) / d, 0.0)


def closest_points(P, V, F) -> ClosestPoints:
    """Closest points of ``P`` on the mesh ``(V, F)`` (inputs already validated)."""
    sqrD, I, C = igl.point_mesh_squared_distance(P, V, F)
    return _closest(V, F, np.sqrt(np.maximum(np.asarray(sqrD, dtype=np.float64).ravel(), 0.0)), I, C)


def _closest(V, F, distance, I, C) -> ClosestPoints:
    """ClosestPoints from libigl's face indices ``I`` and closest points ``C``."""
    tri = F[np.asarray(I, dtype=np.int64).ravel()]
    C = np.asarray(C, dtype=np.float64)
    B = np.asarray(igl.barycentric_coordinates(C, V[tri[:, 0]], V[tri[:, 1]], V[tri[:, 2]]))
    return ClosestPoints(distance=distance, points=C, corners=tri, bary=B)


def signed_closest_points(P, V, F):
    """Closest points of ``P`` on a closed mesh and which side each point is on, in one search.

    The sign is libigl's angle-weighted pseudonormal test at the closest feature (exact for
    a closed, oriented, manifold mesh, such as a template and every fit of it; the winding
    number, not this, is the robust choice for open or self-intersecting meshes).

    Returns
    -------
    cp : ClosestPoints
    inside : (N,) bool ndarray
    """
    S, I, C, _ = igl.signed_distance(P, V, F, sign_type=igl.SIGNED_DISTANCE_TYPE_PSEUDONORMAL)
    S = np.asarray(S, dtype=np.float64).ravel()
    return _closest(V, F, np.abs(S), I, C), S < 0


def closest_on_triangles(P, A, B, C):
    """Closest points of ``P[i]`` on the triangles ``(A[i], B[i], C[i])``, pair by pair.

    The region-by-region construction of Ericson (*Real-Time Collision Detection*, 5.1.5),
    vectorised: vertex, edge or interior region of each triangle, then its barycentric
    coordinates. Degenerate triangles are not expected (a template's faces are not).

    Parameters
    ----------
    P, A, B, C : (N, 3) float ndarray

    Returns
    -------
    points : (N, 3) float ndarray
    bary : (N, 3) float ndarray
        Weights of ``A, B, C`` (non-negative, summing to one).
    """
    ab, ac, ap = B - A, C - A, P - A
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = P - B
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = P - C
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    n = P.shape[0]
    bary = np.zeros((n, 3))
    done = np.zeros(n, bool)

    def put(mask, u, v, w):
        m = mask & ~done
        bary[m, 0], bary[m, 1], bary[m, 2] = u[m], v[m], w[m]
        done[m] = True

    zero, one = np.zeros(n), np.ones(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), one, zero, zero)  # vertex A
        put((d3 >= 0) & (d4 <= d3), zero, one, zero)  # vertex B
        put((d6 >= 0) & (d5 <= d6), zero, zero, one)  # vertex C
        t = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)  # edge AB
        t = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)  # edge AC
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1 - t, t)  # edge BC
        den = va + vb + vc
        put(np.ones(n, bool), va / den, vb / den, vc / den)  # interior
    points = bary[:, :1] * A + bary[:, 1:2] * B + bary[:, 2:] * C
    return points, bary


def scatter_barycentric(cp: ClosestPoints, G: np.ndarray, n: int) -> np.ndarray:
    """``(n, 3)`` gradient on the vertices of a per-closest-point gradient ``G`` ``(N, 3)``."""
    out = np.zeros((n, 3))
    for c in range(3):
        w = cp.bary[:, c : c + 1] * G
        for k in range(3):
            out[:, k] += np.bincount(cp.corners[:, c], weights=w[:, k], minlength=n)
    return out
