"""Mesh Laplacians: cotangent, inverse-edge-length, unweighted, and their mixture.

All matrices here are symmetric positive semi-definite, ``L = D - W`` with ``W`` the edge
weights and ``D`` their row sums (so ``L @ 1 = 0``). Note the sign: libigl's
``cotmatrix`` is negative semi-definite; we return its negation.

The mixed Laplacian of the paper (section 2.2) is
``L_mix = L_cot + lambda_norm L_norm + lambda_unw L_unw``: the cotangent part carries the
geometry, the other two are low-weighted regularisers that keep the operator well
behaved where cotangent weights turn negative (obtuse triangles).
"""

from __future__ import annotations

import igl
import numpy as np
import scipy.sparse as sp

from .._validate import as_mesh, as_positive_float
from ..geometry.edges import mesh_edges

__all__ = [
    "DEFAULT_LAMBDA_NORM",
    "DEFAULT_LAMBDA_UNW",
    "cotangent_laplacian",
    "inverse_edge_length_laplacian",
    "unweighted_laplacian",
    "symmetric_normalized",
    "mixed_laplacian",
]

#: Default weight of the inverse-edge-length Laplacian in :func:`mixed_laplacian`.
DEFAULT_LAMBDA_NORM = 0.1
#: Default weight of the unweighted (combinatorial) Laplacian in :func:`mixed_laplacian`.
DEFAULT_LAMBDA_UNW = 0.1


def _graph_laplacian(E: np.ndarray, w: np.ndarray, n: int) -> sp.csr_matrix:
    i, j = E[:, 0], E[:, 1]
    Wm = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))), shape=(n, n))
    Wm = Wm.tocsr()
    return (sp.diags(np.asarray(Wm.sum(axis=1)).ravel()) - Wm).tocsr()


def cotangent_laplacian(V, F) -> sp.csr_matrix:
    """Cotangent Laplacian, weights ``(cot a_ij + cot b_ij) / 2``: ``-igl.cotmatrix(V, F)``.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix, symmetric positive semi-definite on good meshes.
    """
    V, F = as_mesh(V, F)
    return (-igl.cotmatrix(V, F)).tocsr()


def inverse_edge_length_laplacian(V, F, relative: bool = True) -> sp.csr_matrix:
    """Graph Laplacian with weights ``w_ij = 1 / |x_j - x_i|``.

    Parameters
    ----------
    relative : bool
        Measure lengths in units of the mean edge length (``w_ij = mean / |x_j - x_i|``),
        so the operator, and any basis built from it, does not depend on the unit of
        ``V`` (default). ``False`` gives the raw ``1 / length`` in inverse input units.
    """
    V, F = as_mesh(V, F)
    E = mesh_edges(F, V.shape[0])
    ell = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    if np.any(ell <= 0):
        bad = E[int(np.flatnonzero(ell <= 0)[0])]
        raise ValueError(f"V: vertices {int(bad[0])} and {int(bad[1])} coincide; 1/length is undefined")
    w = 1.0 / ell
    if relative:
        w *= float(np.mean(ell))
    return _graph_laplacian(E, w, V.shape[0])


def unweighted_laplacian(F, n_vertices: int) -> sp.csr_matrix:
    """Combinatorial graph Laplacian ``D - A`` of the mesh edges."""
    E = mesh_edges(F, n_vertices)
    return _graph_laplacian(E, np.ones(E.shape[0]), n_vertices)


def symmetric_normalized(L: sp.spmatrix) -> sp.csr_matrix:
    """Symmetric normalisation ``D^{-1/2} L D^{-1/2}`` with ``D = diag(L)``."""
    d = np.asarray(L.diagonal(), dtype=float)
    if np.any(d <= 0):
        raise ValueError(
            f"L: symmetric normalisation needs a positive diagonal; {int(np.sum(d <= 0))} rows "
            "have none (isolated vertices?)"
        )
    s = sp.diags(1.0 / np.sqrt(d))
    return (s @ L @ s).tocsr()


def mixed_laplacian(
    V,
    F,
    lambda_norm: float = DEFAULT_LAMBDA_NORM,
    lambda_unw: float = DEFAULT_LAMBDA_UNW,
    normalize: bool = False,
) -> sp.csr_matrix:
    """The paper's mixed Laplacian ``L_cot + lambda_norm L_norm + lambda_unw L_unw``.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    lambda_norm : float
        Weight of the inverse-edge-length Laplacian (relative lengths, unit free).
    lambda_unw : float
        Weight of the unweighted Laplacian.
    normalize : bool
        Apply :func:`symmetric_normalized` to the sum.

    Returns
    -------
    (n, n) scipy.sparse.csr_matrix
    """
    V, F = as_mesh(V, F)
    lambda_norm = as_positive_float(lambda_norm, "lambda_norm", allow_zero=True)
    lambda_unw = as_positive_float(lambda_unw, "lambda_unw", allow_zero=True)
    L = cotangent_laplacian(V, F)
    if lambda_norm:
        L = L + lambda_norm * inverse_edge_length_laplacian(V, F)
    if lambda_unw:
        L = L + lambda_unw * unweighted_laplacian(F, V.shape[0])
    L = ((L + L.T) * 0.5).tocsr()
    return symmetric_normalized(L) if normalize else L
