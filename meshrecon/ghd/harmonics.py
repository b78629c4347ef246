"""Graph-harmonic basis: the low-frequency eigenvectors of the mixed Laplacian.

The basis ``U`` (n x K) has orthonormal columns (``U^T U = I``), sorted by eigenvalue;
``K = k^2`` modes by default, ``k`` being the paper's "wave number": the eigenvalues of
the mixed Laplacian on a sphere-like surface come in strips of ``2k - 1`` modes, so
``sum_{i<=k} (2i - 1) = k^2`` modes include whole strips only (paper section 2.2).
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._validate import as_int_in_range, as_mesh
from .laplacian import DEFAULT_LAMBDA_NORM, DEFAULT_LAMBDA_UNW, mixed_laplacian

__all__ = [
    "DEFAULT_WAVE_NUMBER",
    "HarmonicBasis",
    "laplacian_eigenbasis",
    "harmonic_basis",
    "save_basis",
    "load_basis",
]

#: Default wave number ``k``: ``k^2 = 81`` modes.
DEFAULT_WAVE_NUMBER = 9

_DENSE_MAX = 600


@dataclass(frozen=True)
class HarmonicBasis:
    """A graph-harmonic basis on a template mesh.

    Attributes
    ----------
    V0 : (n, 3) float ndarray
        Template vertices the basis was built on.
    F : (m, 3) int ndarray
        Template faces.
    U : (n, K) float ndarray
        Orthonormal eigenvectors, lowest frequency first (``U[:, 0]`` is constant).
    eigenvalues : (K,) float ndarray
        Eigenvalues of the mixed Laplacian, ascending.
    options : dict
        How the Laplacian was built (``lambda_norm``, ``lambda_unw``, ``normalize``).
    """

    V0: np.ndarray
    F: np.ndarray
    U: np.ndarray
    eigenvalues: np.ndarray
    options: dict = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.U.shape[1])

    @property
    def n_vertices(self) -> int:
        return int(self.U.shape[0])

    @property
    def basis_id(self) -> str:
        """A short content hash of template, options and mode count."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.V0, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(self.F, dtype=np.int64).tobytes())
        h.update(json.dumps(self.options, sort_keys=True).encode())
        h.update(str(self.n_modes).encode())
        return h.hexdigest()[:16]


def _sign_fix(U: np.ndarray) -> np.ndarray:
    """Make each column's largest-magnitude entry positive (deterministic signs)."""
    idx = np.argmax(np.abs(U), axis=0)
    signs = np.sign(U[idx, np.arange(U.shape[1])])
    signs[signs == 0] = 1.0
    return U * signs


def laplacian_eigenbasis(L: sp.spmatrix, k: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` smallest eigenpairs of a symmetric positive semi-definite ``L``.

    Uses shift-invert Lanczos (``eigsh`` with ``sigma`` just below zero) from a fixed,
    seeded start vector, then a Rayleigh-Ritz clean-up so that the returned vectors are
    orthonormal to machine precision and sorted; small matrices use dense ``eigh``.

    Returns
    -------
    eigenvalues : (k,) ndarray
    U : (n, k) ndarray
    """
    n = L.shape[0]
    k = as_int_in_range(k, "n_modes", 1, n)
    L = sp.csc_matrix(L, dtype=np.float64)
    if n <= _DENSE_MAX or k >= n - 1:
        w, U = scipy.linalg.eigh(L.toarray())
        w, U = w[:k], U[:, :k]
    else:
        sigma = -1e-3 * float(np.mean(np.abs(L.diagonal())))
        v0 = np.random.default_rng(seed).standard_normal(n)
        _, U = spla.eigsh(L, k=k, sigma=sigma, which="LM", v0=v0)
        Q, _ = np.linalg.qr(U)
        H = Q.T @ (L @ Q)
        w, Z = np.linalg.eigh(0.5 * (H + H.T))
        U = Q @ Z
    order = np.argsort(w, kind="stable")
    return w[order], _sign_fix(U[:, order])


def harmonic_basis(
    V,
    F,
    n_modes: int | None = None,
    wave_number: int = DEFAULT_WAVE_NUMBER,
    lambda_norm: float = DEFAULT_LAMBDA_NORM,
    lambda_unw: float = DEFAULT_LAMBDA_UNW,
    normalize: bool = False,
) -> HarmonicBasis:
    """Build the graph-harmonic basis of a template mesh.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    n_modes : int, optional
        Number of modes K; default ``wave_number ** 2``.
    wave_number : int
        Used when ``n_modes`` is not given.
    lambda_norm, lambda_unw, normalize
        Passed to :func:`meshrecon.ghd.laplacian.mixed_laplacian`.

    Returns
    -------
    HarmonicBasis
    """
    V, F = as_mesh(V, F)
    if n_modes is None:
        n_modes = as_int_in_range(wave_number, "wave_number", 1) ** 2
    n_modes = as_int_in_range(n_modes, "n_modes", 1, V.shape[0])
    L = mixed_laplacian(V, F, lambda_norm=lambda_norm, lambda_unw=lambda_unw, normalize=normalize)
    w, U = laplacian_eigenbasis(L, n_modes)
    opts = {"lambda_norm": float(lambda_norm), "lambda_unw": float(lambda_unw), "normalize": bool(normalize)}
    return HarmonicBasis(V0=V.copy(), F=F.copy(), U=U, eigenvalues=w, options=opts)


def save_basis(basis: HarmonicBasis, path) -> None:
    """Write a basis to ``.npz`` (atomically: a temporary file, then a rename)."""
    path = os.fspath(path)
    if not path.endswith(".npz"):
        raise ValueError(f"path: expected a file name ending in .npz, got {path!r}")
    from ..io.atomic import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(
                fh,
                V0=basis.V0,
                F=basis.F,
                U=basis.U,
                eigenvalues=basis.eigenvalues,
                options=json.dumps(basis.options),
                basis_id=basis.basis_id,
                format="meshrecon-harmonic-basis-1",
            )


def load_basis(path) -> HarmonicBasis:
    """Read a basis written by :func:`save_basis`, checking its content hash."""
    path = os.fspath(path)
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise
    except Exception as exc:
        raise ValueError(f"{path}: not a readable .npz basis file ({exc})") from exc
    with z:
        missing = {"V0", "F", "U", "eigenvalues", "options", "basis_id"} - set(z.files)
        if missing:
            raise ValueError(f"{path}: not a meshrecon basis file; missing arrays {sorted(missing)}")
        V0, F = as_mesh(z["V0"], z["F"], "V0", "F")
        U, w = np.asarray(z["U"], float), np.asarray(z["eigenvalues"], float)
        if U.ndim != 2 or U.shape[0] != V0.shape[0] or w.shape != (U.shape[1],):
            raise ValueError(
                f"{path}: inconsistent basis: U has shape {U.shape}, eigenvalues {w.shape}, "
                f"template has {V0.shape[0]} vertices"
            )
        basis = HarmonicBasis(V0=V0, F=F, U=U, eigenvalues=w, options=json.loads(str(z["options"])))
        stored = str(z["basis_id"])
    if basis.basis_id != stored:
        raise ValueError(f"{path}: basis id mismatch (stored {stored}, content {basis.basis_id}); file corrupted?")
    return basis
