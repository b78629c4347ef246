"""The Graph Harmonic Deformation (GHD) model and its vector-Jacobian product.

Parameters ``theta = (Phi, q, s, t)`` map to vertices

    V = s R(q) (V0 + U Phi) + t,

with ``U`` the harmonic basis (n x K), ``Phi`` (K x 3) the mode coefficients in the
template frame, ``R(q)`` the rotation of the quaternion ``q / |q|``, ``s > 0`` a scale
and ``t`` a translation (paper section 2.2 plus the similarity of section 3.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._validate import as_finite_array
from .harmonics import HarmonicBasis
from .rotation import IDENTITY_QUATERNION, rotation_matrix, rotation_matrix_vjp

__all__ = ["GHDParams", "ghd_vertices", "ghd_vertices_vjp", "project_displacement", "similarity", "similarity_vjp"]


@dataclass
class GHDParams:
    """GHD parameters (or their gradient, which has the same layout).

    Attributes
    ----------
    phi : (K, 3) float ndarray
    q : (4,) float ndarray
        Quaternion ``(w, x, y, z)``; need not be unit.
    s : float
    t : (3,) float ndarray
    """

    phi: np.ndarray
    q: np.ndarray
    s: float
    t: np.ndarray

    @classmethod
    def identity(cls, n_modes: int) -> "GHDParams":
        """No deformation, no rotation, unit scale, no translation."""
        return cls(np.zeros((n_modes, 3)), IDENTITY_QUATERNION.copy(), 1.0, np.zeros(3))

    @property
    def n_modes(self) -> int:
        return int(self.phi.shape[0])

    def to_vector(self) -> np.ndarray:
        """Flatten as ``[phi.ravel(), q, s, t]``, length ``3K + 8``."""
        return np.concatenate([np.ravel(self.phi), self.q, [self.s], self.t])

    @classmethod
    def from_vector(cls, x, n_modes: int) -> "GHDParams":
        """Inverse of :meth:`to_vector`."""
        x = as_finite_array(x, "x", shape=(3 * n_modes + 8,))
        k = 3 * n_modes
        return cls(x[:k].reshape(n_modes, 3).copy(), x[k : k + 4].copy(), float(x[k + 4]), x[k + 5 :].copy())


def _check(basis: HarmonicBasis, params: GHDParams) -> tuple[np.ndarray, np.ndarray, float, np.ndarray]:
    phi = as_finite_array(params.phi, "params.phi", shape=(basis.n_modes, 3))
    q = as_finite_array(params.q, "params.q", shape=(4,))
    t = as_finite_array(params.t, "params.t", shape=(3,))
    s = float(params.s)
    if not np.isfinite(s):
        raise ValueError(f"params.s: expected a finite scale, got {s}")
    return phi, q, s, t


def similarity(Y, q, s: float, t) -> np.ndarray:
    """``s R(q) Y_i + t`` for every row of ``Y`` ``(n, 3)`` (inputs trusted)."""
    return s * (Y @ rotation_matrix(q).T) + t


def similarity_vjp(Y, q, s: float, G):
    """Gradients of ``<G, similarity(Y, q, s, t)>``: ``(dY, dq, ds, dt)``.

    Notes
    -----
    ``dt = sum_i G_i``, ``ds = <G, Y R^T>``, ``dR = s G^T Y`` (then ``dq`` by
    :func:`meshrecon.ghd.rotation.rotation_matrix_vjp`) and ``dY = s G R``.
    """
    R = rotation_matrix(q)
    dq = rotation_matrix_vjp(q, s * (G.T @ Y))
    return s * (G @ R), dq, float(np.sum(G * (Y @ R.T))), G.sum(axis=0)


def ghd_vertices(basis: HarmonicBasis, params: GHDParams) -> np.ndarray:
    """Deformed vertices ``s R(q) (V0 + U Phi) + t``, ``(n, 3)``."""
    phi, q, s, t = _check(basis, params)
    return similarity(basis.V0 + basis.U @ phi, q, s, t)


def ghd_vertices_vjp(basis: HarmonicBasis, params: GHDParams, G) -> GHDParams:
    """Gradient of ``<G, ghd_vertices(basis, params)>`` with respect to every parameter.

    Notes
    -----
    With ``Y = V0 + U Phi`` and ``V_i = s R Y_i + t``:
    ``dt = sum_i G_i``, ``ds = <G, Y R^T>``, ``dR = s G^T Y``, ``dY = s G R`` and
    ``dPhi = U^T dY``; ``dq`` follows from ``dR`` by
    :func:`meshrecon.ghd.rotation.rotation_matrix_vjp`.
    """
    phi, q, s, t = _check(basis, params)
    G = as_finite_array(G, "G", shape=(basis.n_vertices, 3))
    dY, dq, ds, dt = similarity_vjp(basis.V0 + basis.U @ phi, q, s, G)
    return GHDParams(basis.U.T @ dY, dq, ds, dt)


def project_displacement(basis: HarmonicBasis, D) -> np.ndarray:
    """Least-squares GHD coefficients of a displacement field: ``Phi = U^T D``, ``(K, 3)``.

    ``D`` is given in the template frame (``V = V0 + D``); ``U Phi`` is its best
    approximation in the span of the basis since ``U`` is orthonormal.
    """
    D = as_finite_array(D, "D", shape=(basis.n_vertices, 3))
    return basis.U.T @ D
