"""The direct kernels of the dipole sums and their adjoints: NumPy in chunks (``dense``), the compiled
C library (``compiled``) and FMM3D (``fmm``), one forward, one vertex adjoint and one point adjoint each.
"""

from __future__ import annotations

import numpy as np

from .compiled import library, soa as _soa

__all__ = ["KERNELS"]


_FOUR_PI = 4.0 * np.pi


_CHUNK_ELEMENTS = 2_000_000  # pairs per dense chunk (about 16 MB a temporary)


def _chunks(nq: int, ns: int):
    step = max(1, _CHUNK_ELEMENTS // max(ns, 1))
    for i in range(0, nq, step):
        yield slice(i, min(nq, i + step))


def _dense_pairs(X, Qc, c2):
    r = X[None, :, :] - Qc[:, None, :]  # (c, s, 3): r = x_s - q
    r2 = np.einsum("csk,csk->cs", r, r) + c2
    with np.errstate(divide="ignore"):
        inv3 = np.where(r2 > 0, r2 ** -1.5, 0.0)
    return r, r2, inv3


def _dense_forward(X, M, Q, c2):
    out = np.empty(Q.shape[0])
    for sl in _chunks(Q.shape[0], X.shape[0]):
        r, _, inv3 = _dense_pairs(X, Q[sl], c2)
        out[sl] = np.einsum("csk,sk,cs->c", r, M, inv3, optimize=True)
    return out / _FOUR_PI


def _dense_vjp(X, M, Q, w, c2):
    gX = np.zeros_like(X)
    gM = np.zeros_like(X)
    for sl in _chunks(Q.shape[0], X.shape[0]):
        r, r2, inv3 = _dense_pairs(X, Q[sl], c2)
        W3 = w[sl, None] * inv3  # w_q / r^3
        gM += np.einsum("cs,csk->sk", W3, r)
        u = np.einsum("csk,sk->cs", r, M)  # <r, m_s>
        with np.errstate(divide="ignore", invalid="ignore"):
            W5 = np.where(r2 > 0, 3.0 * W3 * u / r2, 0.0)
        gX += M * W3.sum(axis=0)[:, None] - np.einsum("cs,csk->sk", W5, r)
    return gX / _FOUR_PI, gM / _FOUR_PI


def _dense_points_vjp(X, M, Q, w, c2):
    out = np.empty_like(Q)
    for sl in _chunks(Q.shape[0], X.shape[0]):
        r, r2, inv3 = _dense_pairs(X, Q[sl], c2)
        u = np.einsum("csk,sk->cs", r, M)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(r2 > 0, 3.0 * u * inv3 / r2, 0.0)
        field = inv3 @ M - np.einsum("cs,csk->ck", t, r)  # sum_s J(x_s - q) m_s
        out[sl] = -w[sl, None] * field
    return out / _FOUR_PI


def _compiled_forward(X, M, Q, c2):
    out = np.empty(Q.shape[0])
    library().mr_dipole_forward(*_soa(X), *_soa(M), X.shape[0], *_soa(Q), Q.shape[0], out, c2)
    return out


def _compiled_vjp(X, M, Q, w, c2):
    ns = X.shape[0]
    gX, gM, scratch = np.empty(3 * ns), np.empty(3 * ns), np.empty(7 * ns)
    library().mr_dipole_adjoint(*_soa(X), *_soa(M), ns, *_soa(Q), np.ascontiguousarray(w), Q.shape[0],
                                 gX, gM, scratch, c2)
    return gX.reshape(3, ns).T.copy(), gM.reshape(3, ns).T.copy()


def _compiled_points_vjp(X, M, Q, w, c2):
    out = np.empty(3 * Q.shape[0])
    library().mr_dipole_points_vjp(*_soa(X), *_soa(M), X.shape[0], *_soa(Q), np.ascontiguousarray(w), Q.shape[0], out,
                                    c2)
    return out.reshape(3, -1).T.copy()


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


def _fmm_points_vjp(X, M, Q, w, eps):
    out = _fmm(eps=eps, sources=np.ascontiguousarray(X.T), dipvec=np.ascontiguousarray(-M.T),
               targets=np.ascontiguousarray(Q.T), pgt=2)
    return w[:, None] * np.asarray(out.gradtarg, dtype=np.float64).T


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


#: The kernels by kind (``forward``, ``vjp``, ``points_vjp``) and method: what
#: :class:`~meshrecon.dvs.dipoles.DipolePlan` runs.
KERNELS = {
    "forward": {"dense": _dense_forward, "compiled": _compiled_forward, "fmm": _fmm_forward},
    "vjp": {"dense": _dense_vjp, "compiled": _compiled_vjp, "fmm": _fmm_vjp},
    "points_vjp": {"dense": _dense_points_vjp, "compiled": _compiled_points_vjp, "fmm": _fmm_points_vjp},
}
