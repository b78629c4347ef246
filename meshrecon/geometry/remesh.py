"""Isotropic remeshing (gpytoolbox's ``remesh_botsch``), checked.

Botsch and Kobbelt's remesher splits, collapses and flips edges towards one target length and
relaxes the vertices tangentially, projected back onto the input: every triangle close to
equilateral. The wrapper imports gpytoolbox quietly (its package import trips SciPy deprecation
warnings) and checks what comes back, which the library does not: an empty or open result is an
error naming the input, not a mesh.
"""

from __future__ import annotations

import warnings

import numpy as np

from .topology import mesh_report

__all__ = ["isotropic_remesh"]


def isotropic_remesh(V, F, edge_mm: float, iterations: int = 10, name: str = "mesh"):
    """``(V, F)`` remeshed to edges of about ``edge_mm``, projected onto the input surface.

    Raises
    ------
    ValueError
        For a non-positive edge length.
    RuntimeError
        If the result is empty or no longer closed where the input was.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from gpytoolbox import remesh_botsch

    if not (np.isfinite(edge_mm) and edge_mm > 0):
        raise ValueError(f"edge_mm: expected a positive edge length in mm, got {edge_mm}")
    V = np.ascontiguousarray(V, np.float64)
    F = np.ascontiguousarray(F, np.int32)
    closed = mesh_report(V, F).closed
    V2, F2 = remesh_botsch(V, F, int(iterations), float(edge_mm), True)
    V2, F2 = np.asarray(V2, np.float64), np.asarray(F2, np.int64)
    if F2.size == 0 or (closed and not mesh_report(V2, F2).closed):
        raise RuntimeError(f"{name}: isotropic remeshing at {edge_mm:.3g} mm returned "
                           f"{'no faces' if F2.size == 0 else 'an open surface'} from a mesh of {F.shape[0]} faces")
    return V2, F2
