"""Per-face quantities of a triangle mesh and their vector-Jacobian products.

Conventions: ``V`` is ``(n, 3)`` vertex positions, ``F`` is ``(m, 3)`` counter-clockwise
triangles (outward normals by the right-hand rule). Every ``*_vjp(V, F, g)`` returns the
``(n, 3)`` gradient of ``<g, value(V)>`` with respect to ``V``.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_array, as_mesh

__all__ = [
    "scatter_corners",
    "face_area_vectors",
    "face_area_vectors_vjp",
    "face_areas",
    "face_areas_vjp",
    "face_normals",
    "face_normals_vjp",
    "face_centroids",
    "face_centroids_vjp",
    "surface_points",
]


def scatter_corners(F: np.ndarray, G: np.ndarray, n: int) -> np.ndarray:
    """Sum per-corner vectors onto vertices.

    Parameters
    ----------
    F : (m, 3) int ndarray
        Triangles.
    G : (m, 3, 3) float ndarray
        ``G[f, c]`` is the vector to add to vertex ``F[f, c]``.
    n : int
        Number of vertices.

    Returns
    -------
    (n, 3) float ndarray
    """
    idx = F.ravel()
    flat = G.reshape(-1, 3)
    out = np.empty((n, 3))
    for d in range(3):
        out[:, d] = np.bincount(idx, weights=flat[:, d], minlength=n)
    return out


def _corners(V, F):
    return V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]


def face_area_vectors(V, F) -> np.ndarray:
    """Area vectors ``N_f = (x1 - x0) x (x2 - x0) / 2``: unit normal times area.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray

    Returns
    -------
    (m, 3) float ndarray
    """
    V, F = as_mesh(V, F)
    x0, x1, x2 = _corners(V, F)
    return 0.5 * np.cross(x1 - x0, x2 - x0)


def face_area_vectors_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`face_area_vectors`.

    Notes
    -----
    With ``a = x1 - x0``, ``b = x2 - x0`` and ``N = (a x b) / 2``,
    ``<g, dN> = <b x g, da> / 2 + <g x a, db> / 2``, so
    ``dx1 = (b x g) / 2``, ``dx2 = (g x a) / 2`` and ``dx0 = -(dx1 + dx2)``.
    """
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(F.shape[0], 3))
    return _area_vectors_vjp(V, F, g)


def _area_vectors_vjp(V, F, g):
    x0, x1, x2 = _corners(V, F)
    a, b = x1 - x0, x2 - x0
    d1 = 0.5 * np.cross(b, g)
    d2 = 0.5 * np.cross(g, a)
    return scatter_corners(F, np.stack([-(d1 + d2), d1, d2], axis=1), V.shape[0])


def face_areas(V, F) -> np.ndarray:
    """Triangle areas ``A_f = |N_f|``, ``(m,)``."""
    return np.linalg.norm(face_area_vectors(V, F), axis=1)


def face_areas_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`face_areas`: ``dN_f = g_f N_f / |N_f|``."""
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(F.shape[0],))
    N = face_area_vectors(V, F)
    A = _nonzero_areas(N)
    return _area_vectors_vjp(V, F, (g / A)[:, None] * N)


def _nonzero_areas(N: np.ndarray) -> np.ndarray:
    A = np.linalg.norm(N, axis=1)
    scale = max(float(np.max(A)), np.finfo(float).tiny)
    bad = np.flatnonzero(A <= 1e-14 * scale)
    if bad.size:
        raise ValueError(
            f"F: {bad.size} degenerate (zero-area) faces, first is face {int(bad[0])}; "
            "normals and their derivatives are undefined there"
        )
    return A


def face_normals(V, F) -> np.ndarray:
    """Unit outward face normals ``n_f = N_f / |N_f|``, ``(m, 3)``.

    Raises
    ------
    ValueError
        If a face has zero area.
    """
    N = face_area_vectors(V, F)
    return N / _nonzero_areas(N)[:, None]


def face_normals_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`face_normals`: ``dN = (g - n <n, g>) / |N|``."""
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(F.shape[0], 3))
    N = face_area_vectors(V, F)
    A = _nonzero_areas(N)
    n = N / A[:, None]
    gN = (g - n * np.sum(n * g, axis=1, keepdims=True)) / A[:, None]
    return _area_vectors_vjp(V, F, gN)


def face_centroids(V, F) -> np.ndarray:
    """Triangle centroids ``c_f = (x0 + x1 + x2) / 3``, ``(m, 3)``."""
    V, F = as_mesh(V, F)
    return V[F].mean(axis=1)


def face_centroids_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`face_centroids`: each corner receives ``g_f / 3``."""
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(F.shape[0], 3))
    G = np.repeat((g / 3.0)[:, None, :], 3, axis=1)
    return scatter_corners(F, G, V.shape[0])


def surface_points(V, F, n: int, seed: int = 0) -> np.ndarray:
    """``n`` points drawn uniformly (by area) on the surface, seeded: ``(n, 3)``.

    A face is drawn with probability proportional to its area, then a point uniformly in
    it (the square-root-free reflection of the unit square onto the triangle).
    """
    V, F = as_mesh(V, F)
    A = face_areas(V, F)
    if not A.sum() > 0:
        raise ValueError("mesh: has zero area; no surface to sample")
    rng = np.random.default_rng(seed)
    f = rng.choice(F.shape[0], int(n), p=A / A.sum())
    u, v = rng.random(int(n)), rng.random(int(n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    X = V[F[f]]
    return X[:, 0] + u[:, None] * (X[:, 1] - X[:, 0]) + v[:, None] * (X[:, 2] - X[:, 0])
