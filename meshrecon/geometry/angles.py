"""Triangle corner angles, their VJP, and the good-angle ratio (GAR).

Corner ``c`` of face ``f`` is vertex ``F[f, c]``; its two outgoing edges are
``a_c = x_{c+1} - x_c`` and ``b_c = x_{c+2} - x_c`` (indices mod 3). We use the
corner dot product ``d_c = <a_c, b_c>`` and the double area ``W = |a x b|`` (the same for
all three corners), so that ``cot(theta_c) = d_c / W`` and ``theta_c = atan2(W, d_c)``.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_array, as_mesh
from .faces import _area_vectors_vjp, _nonzero_areas, scatter_corners

__all__ = [
    "triangle_angles",
    "triangle_angles_vjp",
    "good_angle_ratio",
    "GOOD_ANGLE_RANGE_DEG",
]

#: Angle range (degrees) of a "good" triangle corner in the paper's GAR (section 4.1).
GOOD_ANGLE_RANGE_DEG = (30.0, 120.0)


def corner_dots(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Corner dot products ``d[f, c] = <x_{c+1} - x_c, x_{c+2} - x_c>``, ``(m, 3)``."""
    X = V[F]
    a = np.roll(X, -1, axis=1) - X
    b = np.roll(X, -2, axis=1) - X
    return np.sum(a * b, axis=2)


def corner_dots_vjp(V: np.ndarray, F: np.ndarray, g: np.ndarray) -> np.ndarray:
    """VJP of :func:`corner_dots` with ``g`` of shape ``(m, 3)``.

    ``d_c = <x_{c+1} - x_c, x_{c+2} - x_c>`` gives ``dx_{c+1} += g_c (x_{c+2} - x_c)``,
    ``dx_{c+2} += g_c (x_{c+1} - x_c)``, ``dx_c -= g_c (x_{c+1} + x_{c+2} - 2 x_c)``.
    """
    X = V[F]
    a = np.roll(X, -1, axis=1) - X
    b = np.roll(X, -2, axis=1) - X
    G = -(g[:, :, None] * (a + b))
    G += np.roll(g[:, :, None] * b, 1, axis=1)  # contribution to corner c+1
    G += np.roll(g[:, :, None] * a, 2, axis=1)  # contribution to corner c+2
    return scatter_corners(F, G, V.shape[0])


def double_areas_vjp(V: np.ndarray, F: np.ndarray, g: np.ndarray) -> np.ndarray:
    """VJP of the double areas ``W_f = 2 |N_f|`` with ``g`` of shape ``(m,)``."""
    X = V[F]
    N = 0.5 * np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    A = _nonzero_areas(N)
    return _area_vectors_vjp(V, F, (2.0 * g / A)[:, None] * N)


def triangle_angles(V, F) -> np.ndarray:
    """Interior corner angles in radians, ``(m, 3)``; ``theta[f, c]`` is at vertex ``F[f, c]``.

    Computed as ``atan2(W, d_c)``, which is accurate for needle and flat triangles alike.
    """
    V, F = as_mesh(V, F)
    X = V[F]
    W = np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    return np.arctan2(W[:, None], corner_dots(V, F))


def triangle_angles_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`triangle_angles`.

    Notes
    -----
    ``theta_c = atan2(W, d_c)`` so ``dtheta_c = (d_c dW - W dd_c) / (d_c^2 + W^2)``.
    """
    V, F = as_mesh(V, F)
    g = as_finite_array(g, "g", shape=(F.shape[0], 3))
    X = V[F]
    W = np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    d = corner_dots(V, F)
    den = d * d + W[:, None] ** 2
    gW = np.sum(g * d / den, axis=1)
    gd = -g * W[:, None] / den
    return double_areas_vjp(V, F, gW) + corner_dots_vjp(V, F, gd)


def good_angle_ratio(V, F, angle_range_deg: tuple[float, float] = GOOD_ANGLE_RANGE_DEG) -> float:
    """Fraction of triangles whose three angles all lie in ``angle_range_deg``.

    The paper's mesh-quality measure (GAR, section 4.1): a triangle is good when every
    angle is in [30, 120] degrees.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    angle_range_deg : (float, float)
        Inclusive range of good angles in degrees.

    Returns
    -------
    float in [0, 1]
    """
    lo, hi = angle_range_deg
    if not (0.0 <= lo < hi <= 180.0):
        raise ValueError(f"angle_range_deg: expected 0 <= lo < hi <= 180, got {angle_range_deg}")
    theta = np.degrees(triangle_angles(V, F))
    good = np.all((theta >= lo) & (theta <= hi), axis=1)
    return float(np.mean(good))
