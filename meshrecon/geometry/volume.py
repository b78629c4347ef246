"""Enclosed volume of a closed triangle mesh by the divergence theorem (paper eq. 9)."""

from __future__ import annotations

import numpy as np

from .._validate import as_mesh
from .faces import scatter_corners

__all__ = ["enclosed_volume", "enclosed_volume_vjp"]


def enclosed_volume(V, F) -> float:
    """Signed volume enclosed by a closed, outward-oriented mesh (mm^3 for mm input).

    Notes
    -----
    Eq. 9 of the paper, ``vol = 1/3 sum_f <n_f, c_f> A_f``, equals the sum of signed
    tetrahedra ``vol = 1/6 sum_f <x0, x1 x x2>`` (the two differ only by terms that cancel
    on a closed surface; we evaluate the tetrahedral form, which is exact for any closed
    mesh and translation invariant). Negative for an inward-oriented mesh.
    """
    V, F = as_mesh(V, F)
    x0, x1, x2 = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.sum(x0 * np.cross(x1, x2)) / 6.0)


def enclosed_volume_vjp(V, F, g: float = 1.0) -> np.ndarray:
    """Gradient of ``g * enclosed_volume(V, F)``, ``(n, 3)``.

    Notes
    -----
    ``d/dx0 <x0, x1 x x2> = x1 x x2`` and cyclically, so vertex ``v`` receives
    ``g/6 sum (x_{c+1} x x_{c+2})`` over its corners: a third of its incident area vectors.
    """
    V, F = as_mesh(V, F)
    g = float(g)
    X = V[F]
    G = np.cross(np.roll(X, -1, axis=1), np.roll(X, -2, axis=1)) * (g / 6.0)
    return scatter_corners(F, G, V.shape[0])
