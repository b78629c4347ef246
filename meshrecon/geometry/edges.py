"""Unique undirected edges of a triangle mesh and their lengths, with VJP."""

from __future__ import annotations

import numpy as np

from .._validate import as_faces, as_finite_array, as_mesh

__all__ = ["mesh_edges", "edge_lengths", "edge_lengths_vjp"]


def mesh_edges(F, n_vertices: int | None = None) -> np.ndarray:
    """Unique undirected edges ``(k, 2)`` with ``E[:, 0] < E[:, 1]``, sorted lexicographically.

    Parameters
    ----------
    F : (m, 3) int ndarray
    n_vertices : int, optional
        Number of vertices, for index validation (defaults to ``F.max() + 1``).
    """
    F = np.asarray(F)
    if n_vertices is None:
        n_vertices = int(F.max()) + 1 if F.size and np.issubdtype(F.dtype, np.number) else 0
    F = as_faces(F, n_vertices)
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    E.sort(axis=1)
    return np.unique(E, axis=0)


def edge_lengths(V, F) -> np.ndarray:
    """Lengths of :func:`mesh_edges` (same order), ``(k,)``."""
    V, F = as_mesh(V, F)
    E = mesh_edges(F, V.shape[0])
    return np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)


def edge_lengths_vjp(V, F, g) -> np.ndarray:
    """VJP of :func:`edge_lengths`: ``dx_j = g u``, ``dx_i = -g u`` with ``u`` the unit edge."""
    V, F = as_mesh(V, F)
    E = mesh_edges(F, V.shape[0])
    g = as_finite_array(g, "g", shape=(E.shape[0],))
    e = V[E[:, 1]] - V[E[:, 0]]
    ell = np.linalg.norm(e, axis=1)
    if np.any(ell == 0):
        raise ValueError(f"V: edge {int(np.flatnonzero(ell == 0)[0])} has zero length; its derivative is undefined")
    ge = (g / ell)[:, None] * e
    out = np.zeros_like(V)
    for d in range(3):
        out[:, d] = np.bincount(E[:, 1], weights=ge[:, d], minlength=V.shape[0]) - np.bincount(
            E[:, 0], weights=ge[:, d], minlength=V.shape[0]
        )
    return out
