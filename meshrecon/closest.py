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

__all__ = ["ClosestPoints", "closest_points", "scatter_barycentric"]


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
    tri = F[np.asarray(I, dtype=np.int64).ravel()]
    C = np.asarray(C, dtype=np.float64)
    B = np.asarray(igl.barycentric_coordinates(C, V[tri[:, 0]], V[tri[:, 1]], V[tri[:, 2]]))
    dist = np.sqrt(np.maximum(np.asarray(sqrD, dtype=np.float64).ravel(), 0.0))
    return ClosestPoints(distance=dist, points=C, corners=tri, bary=B)


def scatter_barycentric(cp: ClosestPoints, G: np.ndarray, n: int) -> np.ndarray:
    """``(n, 3)`` gradient on the vertices of a per-closest-point gradient ``G`` ``(N, 3)``."""
    out = np.zeros((n, 3))
    for c in range(3):
        w = cp.bary[:, c : c + 1] * G
        for k in range(3):
            out[:, k] += np.bincount(cp.corners[:, c], weights=w[:, k], minlength=n)
    return out
