"""Sums of point dipoles at query points, and their exact adjoint.

The quadratures of the Gauss integral (paper eqs. 3 and 4) are both a dipole sum

    o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / |x_s - q|^3,

with sources ``x_s`` (vertices or face centroids) and moments ``m_s`` (area-weighted
normals). This module evaluates it and its vector-Jacobian product

    dL/dm_s = 1/(4 pi) sum_q w_q K(x_s - q),          K(r) = r / |r|^3,
    dL/dx_s = 1/(4 pi) sum_q w_q J(x_s - q) m_s,      J(r) = I/|r|^3 - 3 r r^T / |r|^5,

for a cotangent ``w`` (``dL/do``), by two strategies with the same numbers:

* ``"dense"``: direct summation in NumPy, chunked over queries so memory stays bounded
  (about ``chunk * n_sources * 8`` bytes a temporary); the reference.
* ``"fmm"``: the Laplace fast multipole method of FMM3D (``fmm3dpy``). The forward is
  the potential of dipoles ``-m_s`` at the queries; the adjoint is the field (gradient)
  and Hessian at the sources of charges ``w_q`` at the queries:
  ``dL/dm = -grad Psi`` and ``dL/dx = -Hess(Psi) m`` with ``Psi = sum_q w_q / (4 pi r)``.
  ``eps`` is FMM3D's requested relative precision.

``"auto"`` uses dense below ``DENSE_MAX_PAIRS`` source-query pairs and FMM above (the
crossover measured by ``benchmarks/bench_occupancy.py``). A query that coincides with a
source skips that source (as FMM3D does): the kernel is singular there.
"""

from __future__ import annotations

import numpy as np

from ._validate import as_finite_array, as_points, as_positive_float

__all__ = [
    "DENSE_MAX_PAIRS",
    "DEFAULT_EPS",
    "dipole_sum",
    "dipole_sum_vjp",
]

#: Source-query pairs up to which ``method="auto"`` sums directly.
DENSE_MAX_PAIRS = 4_000_000
#: Default FMM precision.
DEFAULT_EPS = 1e-6
_FOUR_PI = 4.0 * np.pi
_CHUNK_ELEMENTS = 2_000_000  # pairs per dense chunk (about 16 MB a temporary)


def _choose(method: str, n_sources: int, n_queries: int) -> str:
    if method not in ("auto", "dense", "fmm"):
        raise ValueError(f"method: expected 'auto', 'dense' or 'fmm', got {method!r}")
    if method == "auto":
        return "dense" if n_sources * n_queries <= DENSE_MAX_PAIRS else "fmm"
    return method


def _check(X, M, Q):
    X = as_finite_array(X, "sources", shape=(None, 3))
    M = as_finite_array(M, "moments", shape=(X.shape[0], 3))
    Q = as_points(Q, "points")
    return X, M, Q


def _chunks(nq: int, ns: int):
    step = max(1, _CHUNK_ELEMENTS // max(ns, 1))
    for i in range(0, nq, step):
        yield slice(i, min(nq, i + step))


def _dense_pairs(X, Qc):
    r = X[None, :, :] - Qc[:, None, :]  # (c, s, 3): r = x_s - q
    r2 = np.einsum("csk,csk->cs", r, r)
    with np.errstate(divide="ignore"):
        inv3 = np.where(r2 > 0, r2 ** -1.5, 0.0)
    return r, r2, inv3


def _dense_forward(X, M, Q):
    out = np.empty(Q.shape[0])
    for sl in _chunks(Q.shape[0], X.shape[0]):
        r, _, inv3 = _dense_pairs(X, Q[sl])
        out[sl] = np.einsum("csk,sk,cs->c", r, M, inv3, optimize=True)
    return out / _FOUR_PI


def _dense_vjp(X, M, Q, w):
    gX = np.zeros_like(X)
    gM = np.zeros_like(X)
    for sl in _chunks(Q.shape[0], X.shape[0]):
        r, r2, inv3 = _dense_pairs(X, Q[sl])
        W3 = w[sl, None] * inv3  # w_q / r^3
        gM += np.einsum("cs,csk->sk", W3, r)
        u = np.einsum("csk,sk->cs", r, M)  # <r, m_s>
        with np.errstate(divide="ignore", invalid="ignore"):
            W5 = np.where(r2 > 0, 3.0 * W3 * u / r2, 0.0)
        gX += M * W3.sum(axis=0)[:, None] - np.einsum("cs,csk->sk", W5, r)
    return gX / _FOUR_PI, gM / _FOUR_PI


def _fmm(**kw):
    import fmm3dpy

    out = fmm3dpy.lfmm3d(**kw)
    if getattr(out, "ier", 0) not in (0, None):
        raise RuntimeError(f"fmm3dpy.lfmm3d failed with error code {out.ier}")
    return out


def _fmm_forward(X, M, Q, eps):
    out = _fmm(eps=eps, sources=np.ascontiguousarray(X.T), dipvec=np.ascontiguousarray(-M.T),
               targets=np.ascontiguousarray(Q.T), pgt=1)
    return np.asarray(out.pottarg, dtype=np.float64)


def _fmm_vjp(X, M, Q, w, eps):
    out = _fmm(eps=eps, sources=np.ascontiguousarray(Q.T), charges=np.ascontiguousarray(w),
               targets=np.ascontiguousarray(X.T), pgt=3)
    grad = np.asarray(out.gradtarg).T  # (s, 3)
    h = np.asarray(out.hesstarg)  # (6, s): xx, yy, zz, xy, xz, yz
    H = np.empty((X.shape[0], 3, 3))
    H[:, 0, 0], H[:, 1, 1], H[:, 2, 2] = h[0], h[1], h[2]
    H[:, 0, 1] = H[:, 1, 0] = h[3]
    H[:, 0, 2] = H[:, 2, 0] = h[4]
    H[:, 1, 2] = H[:, 2, 1] = h[5]
    gX = -np.einsum("skl,sl->sk", H, M)
    return gX, -grad


def dipole_sum(X, M, Q, method: str = "auto", eps: float = DEFAULT_EPS) -> np.ndarray:
    """``o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / |x_s - q|^3`` at every query.

    Parameters
    ----------
    X : (S, 3) float ndarray
        Source positions.
    M : (S, 3) float ndarray
        Dipole moments.
    Q : (N, 3) float ndarray
        Query points.
    method : {"auto", "dense", "fmm"}
    eps : float
        FMM precision (ignored by ``"dense"``).

    Returns
    -------
    (N,) float ndarray
    """
    X, M, Q = _check(X, M, Q)
    eps = as_positive_float(eps, "eps")
    if _choose(method, X.shape[0], Q.shape[0]) == "dense":
        return _dense_forward(X, M, Q)
    return _fmm_forward(X, M, Q, eps)


def dipole_sum_vjp(X, M, Q, w, method: str = "auto", eps: float = DEFAULT_EPS, prune: float = 0.0):
    """Gradients of ``<w, dipole_sum(X, M, Q)>`` with respect to ``X`` and ``M``.

    Parameters
    ----------
    w : (N,) float ndarray
        Cotangent (``dL/do``).
    prune : float
        Drop queries with ``|w_q| <= prune * max|w|`` before summing (0 keeps all). A
        sharpened occupancy has vanishing ``w`` away from the surface; ``prune=1e-15``
        changes the result by less than ``N * 1e-15`` relative.

    Returns
    -------
    dX, dM : (S, 3) float ndarrays
    """
    X, M, Q = _check(X, M, Q)
    w = as_finite_array(w, "w", shape=(Q.shape[0],))
    eps = as_positive_float(eps, "eps")
    prune = as_positive_float(prune, "prune", allow_zero=True)
    if prune > 0:
        keep = np.abs(w) > prune * float(np.max(np.abs(w), initial=0.0))
        Q, w = Q[keep], w[keep]
    if Q.shape[0] == 0 or not np.any(w):
        return np.zeros_like(X), np.zeros_like(X)
    if _choose(method, X.shape[0], Q.shape[0]) == "dense":
        return _dense_vjp(X, M, Q, w)
    return _fmm_vjp(X, M, Q, w, eps)
