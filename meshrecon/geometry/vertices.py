"""Per-vertex quantities: area-weighted normals and dual areas, with VJPs.

These are the ingredients of the paper's vertex quadrature of the Gauss integral
(eq. 3): ``Ocp(q) = 1/(4 pi) sum_v <n_v, E_q(v)> A*_v``.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_array, as_mesh
from .angles import corner_dots, corner_dots_vjp, double_areas_vjp
from .faces import _area_vectors_vjp, face_area_vectors, scatter_corners

__all__ = [
    "largest_displacement",
    "vertex_area_vectors",
    "vertex_normals",
    "vertex_normals_vjp",
    "barycentric_areas",
    "barycentric_areas_vjp",
    "mixed_voronoi_areas",
    "mixed_voronoi_areas_vjp",
]


def vertex_area_vectors(V, F) -> np.ndarray:
    """Sum of incident face area vectors, ``m_v = sum_{f ni v} N_f``, ``(n, 3)``.

    Its direction is the area-weighted vertex normal.
    """
    V, F = as_mesh(V, F)
    N = face_area_vectors(V, F)
    return scatter_corners(F, np.repeat(N[:, None, :], 3, axis=1), V.shape[0])


def _unit(m: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    r = np.linalg.norm(m, axis=1)
    scale = max(float(np.max(r)), np.finfo(float).tiny)
    bad = np.flatnonzero(r <= 1e-14 * scale)
    if bad.size:
        raise ValueError(
            f"V: {what} is undefined at {bad.size} vertices (first is vertex {int(bad[0])}): "
            "the vertex is unreferenced or its incident area vectors cancel"
        )
    return m / r[:, None], r


def vertex_normals(V, F) -> np.ndarray:
    """Area-weighted unit vertex normals ``n_v = m_v / |m_v|``, ``(n, 3)``.

    See Also
    --------
    vertex_area_vectors
    """
    return _unit(vertex_area_vectors(V, F), "the vertex normal")[0]


def vertex_normals_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`vertex_normals`.

    Notes
    -----
    ``n = m / |m|`` gives ``dm = (g - n <n, g>) / |m|``; every incident face area vector
    receives ``dm`` of its three corners, ``dN_f = sum_c dm[F[f, c]]``, which then flows
    through :func:`~meshrecon.geometry.faces.face_area_vectors_vjp`.
    """
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(V.shape[0], 3))
    n, r = _unit(vertex_area_vectors(V, F), "the vertex normal")
    gm = (g - n * np.sum(n * g, axis=1, keepdims=True)) / r[:, None]
    gN = gm[F].sum(axis=1)
    return _area_vectors_vjp(V, F, gN)


def barycentric_areas(V, F) -> np.ndarray:
    """Barycentric dual areas: a third of the incident face areas, ``(n,)``."""
    V, F = as_mesh(V, F)
    A = np.linalg.norm(face_area_vectors(V, F), axis=1)
    return np.bincount(F.ravel(), weights=np.repeat(A / 3.0, 3), minlength=V.shape[0])


def barycentric_areas_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`barycentric_areas`: each face area receives ``sum_c g[F[f, c]] / 3``."""
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(V.shape[0],))
    gA = g[F].sum(axis=1) / 3.0
    return double_areas_vjp(V, F, 0.5 * gA)


def _voronoi_terms(V, F):
    X = V[F]
    W = np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    d = corner_dots(V, F)
    # l2[f, c]: squared length of the edge opposite corner c (from c+1 to c+2)
    l2 = np.sum((np.roll(X, -2, axis=1) - np.roll(X, -1, axis=1)) ** 2, axis=2)
    obtuse = np.any(d < 0.0, axis=1)
    return X, W, d, l2, obtuse


def mixed_voronoi_areas(V, F) -> np.ndarray:
    """Mixed Voronoi dual areas of Meyer et al. (2003), ``(n,)``.

    For a non-obtuse triangle, corner ``c`` receives its Voronoi area
    ``(l_{c+1}^2 cot theta_{c+1} + l_{c+2}^2 cot theta_{c+2}) / 8`` where ``l_k`` is the
    length of the edge opposite corner ``k``. For an obtuse triangle the obtuse corner
    receives half the area and the other two a quarter each. The areas sum to the
    surface area. This matches ``igl.massmatrix(..., MASSMATRIX_TYPE_VORONOI)``.
    """
    V, F = as_mesh(V, F)
    X, W, d, l2, obtuse = _voronoi_terms(V, F)
    if np.any(W <= 0):
        bad = int(np.flatnonzero(W <= 0)[0])
        raise ValueError(f"F: face {bad} is degenerate (zero area); Voronoi areas are undefined")
    cot = d / W[:, None]
    lc = l2 * cot
    Ac = (np.roll(lc, -1, axis=1) + np.roll(lc, -2, axis=1)) / 8.0
    Ac_obtuse = np.where(d < 0.0, W[:, None] / 4.0, W[:, None] / 8.0)
    Ac = np.where(obtuse[:, None], Ac_obtuse, Ac)
    return np.bincount(F.ravel(), weights=Ac.ravel(), minlength=V.shape[0])


def mixed_voronoi_areas_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`mixed_voronoi_areas` (away from right-angled corners, where it kinks).

    Notes
    -----
    With corner cotangent ``k_c = d_c / W``: in a non-obtuse face
    ``A_c = (l_{c+1}^2 k_{c+1} + l_{c+2}^2 k_{c+2}) / 8``, so with ``h_c = g_{c+1} + g_{c+2}``
    (the corners whose area contains edge ``c``), ``d l_c^2 = h_c k_c / 8`` and
    ``d k_c = h_c l_c^2 / 8``; then ``d d_c = dk_c / W`` and ``dW = -sum_c dk_c d_c / W^2``.
    In an obtuse face ``A_c = W / 4`` (obtuse corner) or ``W / 8``.
    """
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(V.shape[0],))
    X, W, d, l2, obtuse = _voronoi_terms(V, F)
    gc = g[F]  # (m, 3) cotangent of each corner area
    cot = d / W[:, None]
    h = np.roll(gc, -1, axis=1) + np.roll(gc, -2, axis=1)
    gl2 = np.where(obtuse[:, None], 0.0, h * cot / 8.0)
    gk = np.where(obtuse[:, None], 0.0, h * l2 / 8.0)
    gd = gk / W[:, None]
    gW = -np.sum(gk * d, axis=1) / W**2
    gW += np.where(obtuse, np.sum(gc * np.where(d < 0.0, 0.25, 0.125), axis=1), 0.0)
    # l2_c = |x_{c+2} - x_{c+1}|^2
    e = np.roll(X, -2, axis=1) - np.roll(X, -1, axis=1)
    ge = 2.0 * gl2[:, :, None] * e
    G = np.roll(ge, 2, axis=1) - np.roll(ge, 1, axis=1)
    return scatter_corners(F, G, V.shape[0]) + corner_dots_vjp(V, F, gd) + double_areas_vjp(V, F, gW)


def largest_displacement(A, B) -> float:
    """``max_i |A_i - B_i|``: how far the farthest of corresponding points moved (the bound the
    narrow band and the thickness term's skip rest on)."""
    return float(np.sqrt(np.max(np.sum((np.asarray(A) - np.asarray(B)) ** 2, axis=1))))
