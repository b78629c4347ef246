"""Self-intersections of a triangle mesh: which pairs of triangles cross each other.

What can go wrong in a fit that keeps the template's connectivity: a wall folded through
itself, the endocardium pushed through the epicardium. The count is the same as Open3D's
``TriangleMesh.get_self_intersecting_triangles`` (checked against it in the tests), without
importing Open3D (0.5 s, most of it its plotting extras) into every fit's report:

1. candidate pairs: triangles whose bounding spheres (about their centroids) overlap, from a
   k-d tree over the centroids (``scipy.spatial.cKDTree.query_pairs``);
2. pairs sharing a vertex are left out (neighbours touch by construction), as Open3D does;
3. two triangles cross when an edge of either passes through the other: a segment-triangle
   test (Moller-Trumbore, the segment's parameter in [0, 1]) for the six edges of a pair,
   vectorised over the pairs.

Coplanar overlapping triangles (no edge crosses the other's plane) are not counted; a fit's
mesh does not produce them generically.
"""

from __future__ import annotations

import numpy as np

__all__ = ["self_intersecting_pairs"]


def _segments_cross(P0, P1, A, B, C, eps: float = 1e-12) -> np.ndarray:
    """Whether segment ``P0 P1`` passes through triangle ``A B C``, row by row."""
    d = P1 - P0
    e1, e2 = B - A, C - A
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    scale = np.linalg.norm(d, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    ok = np.abs(det) > eps * np.maximum(scale, 1e-300)  # not parallel to the plane
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = P0 - A
        u = f * np.einsum("ij,ij->i", s, h)
        q = np.cross(s, e1)
        v = f * np.einsum("ij,ij->i", d, q)
        t = f * np.einsum("ij,ij->i", e2, q)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def self_intersecting_pairs(V, F) -> np.ndarray:
    """``(k, 2)`` indices of the pairs of faces that cross each other (``i < j``), inputs trusted.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    """
    from scipy.spatial import cKDTree

    V = np.asarray(V, float)
    F = np.asarray(F, np.int64)
    if F.shape[0] < 2:
        return np.zeros((0, 2), np.int64)
    T = V[F]
    c = T.mean(axis=1)
    r = np.sqrt(np.max(np.sum((T - c[:, None]) ** 2, axis=2), axis=1))
    pairs = cKDTree(c).query_pairs(2.0 * float(r.max()) * (1 + 1e-9), output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), np.int64)
    i, j = pairs[:, 0], pairs[:, 1]
    keep = np.linalg.norm(c[i] - c[j], axis=1) <= (r[i] + r[j]) * (1 + 1e-9)
    keep &= ~np.any(F[i][:, :, None] == F[j][:, None, :], axis=(1, 2))
    i, j = i[keep], j[keep]
    hit = np.zeros(i.size, bool)
    for a, b in ((i, j), (j, i)):  # the edges of a through the triangle b
        Ta, Tb = T[a], T[b]
        for k in range(3):
            hit |= _segments_cross(Ta[:, k], Ta[:, (k + 1) % 3], Tb[:, 0], Tb[:, 1], Tb[:, 2])
    out = np.stack([i[hit], j[hit]], axis=1)
    out.sort(axis=1)
    return out[np.lexsort((out[:, 1], out[:, 0]))]
