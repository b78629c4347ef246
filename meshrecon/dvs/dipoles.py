"""Sums of point dipoles at query points, and their exact adjoint.

The quadratures of the Gauss integral (paper eqs. 3 and 4) are both a dipole sum::

    o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / |x_s - q|^3,

with sources ``x_s`` (vertices or face centroids) and moments ``m_s`` (area-weighted
normals). This module evaluates it and its vector-Jacobian product::

    dL/dm_s = 1/(4 pi) sum_q w_q K(x_s - q),          K(r) = r / |r|^3,
    dL/dx_s = 1/(4 pi) sum_q w_q J(x_s - q) m_s,      J(r) = I/|r|^3 - 3 r r^T / |r|^5,

for a cotangent ``w`` (``dL/do``), by three exact strategies with the same numbers, and one
approximation.

**Core.** Every function takes ``core`` ``c`` (mm, default 0): the kernel regularised as
``K_c(r) = r / (|r|^2 + c^2)^{3/2}`` (the field of a Plummer-softened charge; ``J`` likewise
with ``|r|^2 + c^2`` in place of ``|r|^2``). ``c = 0`` is the Gauss kernel itself. A core much
smaller than the spacing of the sources leaves the far field unchanged (relative
``O(c^2 / r^2)``) and removes the singular spikes of the quadrature next to each source,
where a sharpened occupancy otherwise swings between 0 and 1 within a fraction of a
millimetre (what stops a fit's line searches; see :func:`meshrecon.fitting.stages.occupancy_model`).
The compiled, tree and dense strategies support it; FMM3D's Laplace kernel has no core, so
``method="fmm"`` with ``core > 0`` is refused and ``"auto"`` does not pick it.

The strategies:

* ``"dense"``: direct summation in NumPy, chunked over queries so memory stays bounded
  (about ``chunk * n_sources * 8`` bytes a temporary); the reference.
* ``"compiled"``: the same direct summation in C (``meshrecon/dvs/_dipole_kernels.c``, built by
  ``pip install``; AVX-512 or AVX2 where the CPU has them, POSIX threads over the cores,
  ``MESHRECON_THREADS`` or ``OMP_NUM_THREADS`` honoured; no thread pool outlives a call, so
  it is safe to use before and after ``fork``), called through ctypes. It differs from ``"dense"`` by
  rounding only (relative differences ~1e-15: the order of the sums, and ``1/sqrt`` by a
  hardware estimate refined with Newton steps to full double precision). Optional: where no compiler was available at install
  time, :func:`compiled_available` is false and ``"auto"`` never picks it.
* ``"fmm"``: the Laplace fast multipole method of FMM3D (``fmm3dpy``). The forward is
  the potential of dipoles ``-m_s`` at the queries; the adjoint is the field (gradient)
  and Hessian at the sources of charges ``w_q`` at the queries:
  ``dL/dm = -grad Psi`` and ``dL/dx = -Hess(Psi) m`` with ``Psi = sum_q w_q / (4 pi r)``.
  ``eps`` is FMM3D's requested relative precision.

* ``"tree"``: a Barnes-Hut tree code with second-order expansions and its exact adjoint, in
  the same compiled kernel (:mod:`meshrecon.dvs.tree`); ``theta`` sets its accuracy (relative
  error ~1e-4 of the value at the default). ``O((S + N) log S)``.

``"auto"`` (:func:`chosen_method`) uses the compiled direct sums below ``TREE_MIN_PAIRS``
source-query pairs or ``TREE_MIN_SOURCES`` sources and the tree code above (the direct sums
are exact; the tree wins once both are large, and beats FMM3D at every size measured); without the compiled kernel, dense NumPy up to
``DENSE_MAX_PAIRS`` pairs and FMM above. :func:`dipole_plan` builds what a strategy needs
once for a forward and its pull-backs (the tree code's plan). The crossovers are measured by
``benchmarks/bench_dipoles.py``: on 2 cores with AVX-512 the compiled forward + adjoint
costs 0.9-1.4 ns a pair, FMM3D (``eps=1e-6``) tens of microseconds a point, and the
compiled sum still won at 32 000 sources x 400 000 points (17.5 s vs 22.0 s). A query that coincides with a
source skips that source (as FMM3D does): the kernel is singular there.

Why a compiled direct sum rather than the FMM: the PyPI build of FMM3D is single-threaded
with about 0.1 s of fixed cost a call; for the 4 000 vertices of an 8 000-face template and
50 000 points it takes 0.7 s (forward) + 0.9 s (adjoint with Hessians) at ``eps=1e-6``;
the compiled forward + adjoint takes 0.18 s. The
direct sum is 2e8 pairs, a few nanoseconds each on one core when vectorised: exact, and
faster until both sides reach tens of thousands.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_choice, as_finite_array, as_points, as_positive_float
from .compiled import check_core, compiled_available
from .dipole_kernels import KERNELS
from .tree import DEFAULT_THETA, DipoleTree, check_theta

__all__ = ["check_method", "chosen_method", "DENSE_MAX_PAIRS", "DEFAULT_EPS", "TREE_MIN_PAIRS", "TREE_MIN_SOURCES",
           "dipole_plan", "dipole_sum", "dipole_sum_vjp", "dipole_sum_points_vjp", "tree_error"]

#: Source-query pairs up to which ``method="auto"`` sums directly.
DENSE_MAX_PAIRS = 4_000_000
#: Default FMM precision.
DEFAULT_EPS = 1e-6
#: ``method="auto"`` uses the tree code instead of the compiled direct sums from this many
#: source-query pairs and sources (``benchmarks/bench_dipoles.py``: on 2 cores the tree won
#: from 6e6 pairs at 2 000 sources and 3e7 at 1 000, never below 1 000 sources).
TREE_MIN_PAIRS = 10_000_000
TREE_MIN_SOURCES = 1_500
#: :func:`dipole_plan` reuses the last tree built for the same sizes and angle while no
#: source or query moved more than this fraction of the sources' extent since.
PLAN_REUSE_TOL = 1e-3
_PLANS: dict = {}  # (sources, queries, theta) -> (X at build, Q at build, DipoleTree)


METHODS = ("auto", "dense", "compiled", "fmm", "tree")
def check_method(method: str) -> str:
    """``method`` if it names a strategy, else a ValueError listing them."""
    return as_choice(method, "method", METHODS)


def chosen_method(method: str, n_sources: int, n_queries: int, core: float = 0.0) -> str:
    """The strategy ``method`` resolves to for ``n_sources`` sources and ``n_queries`` queries
    (with a ``core``, never FMM3D: it has no regularised kernel)."""
    check_method(method)
    core = check_core(core)
    pairs = n_sources * n_queries
    if method == "fmm" and core > 0:
        raise ValueError(f"method='fmm': FMM3D has no regularised kernel, got core={core} mm; use core=0 or "
                         "method='auto', 'compiled', 'tree' or 'dense'")
    if method == "auto":
        if compiled_available():
            return "tree" if pairs >= TREE_MIN_PAIRS and n_sources >= TREE_MIN_SOURCES else "compiled"
        return "dense" if pairs <= DENSE_MAX_PAIRS or core > 0 else "fmm"
    if method in ("compiled", "tree") and not compiled_available():
        raise RuntimeError(f"method={method!r}: the compiled dipole kernels (meshrecon.dvs._dipole_kernels) were not "
                           "built when meshrecon was installed (no C compiler?); reinstall with a C compiler "
                           "(pip install -e .) or use method='auto', 'dense' or 'fmm'")
    return method


def _check(X, M, Q):
    X = as_finite_array(X, "sources", shape=(None, 3))
    M = as_finite_array(M, "moments", shape=(X.shape[0], 3))
    Q = as_points(Q, "points")
    return X, M, Q


class DipolePlan:
    """What one strategy needs for fixed source and query sets, built once (:func:`dipole_plan`).

    ``forward(X, M, Q)``, ``vjp(X, M, Q, w)`` and ``points_vjp(X, M, Q, w)`` are the three
    kernels at sources, moments and queries of the sizes the plan was made for (the tree
    code's plan holds its tree and interaction lists; the direct strategies hold nothing), with
    the plan's ``core`` (mm). Inputs are trusted: the public functions validate them.
    """

    def __init__(self, method: str, eps: float, tree=None, core: float = 0.0):
        self.method, self.eps, self.tree, self.core = method, eps, tree, float(core)

    def _call(self, kind, X, M, Q, *w):
        if self.tree is not None:
            return getattr(self.tree, kind)(X, M, Q, *w, core=self.core)
        fn = KERNELS[kind][self.method]
        return fn(X, M, Q, *w, self.eps) if self.method == "fmm" else fn(X, M, Q, *w, self.core ** 2)

    def forward(self, X, M, Q):
        return self._call("forward", X, M, Q)

    def vjp(self, X, M, Q, w):
        if Q.shape[0] == 0 or not np.any(w):
            return np.zeros_like(X), np.zeros_like(X)
        return self._call("vjp", X, M, Q, w)

    def points_vjp(self, X, M, Q, w):
        if Q.shape[0] == 0 or not np.any(w):
            return np.zeros_like(Q)
        return self._call("points_vjp", X, M, Q, w)


def dipole_plan(X, Q, method: str = "auto", eps: float = DEFAULT_EPS, theta: float = DEFAULT_THETA,
                core: float = 0.0) -> DipolePlan:
    """The strategy ``method`` resolves to for sources ``X`` and queries ``Q``, set up once.

    Parameters
    ----------
    X : (S, 3) float ndarray
    Q : (N, 3) float ndarray
    method : {"auto", "dense", "compiled", "fmm", "tree"}
    eps : float
        FMM precision.
    theta : float
        Opening angle of the tree code.
    core : float
        Core radius of the kernel in mm (0: the Gauss kernel; see the module notes).

    Returns
    -------
    DipolePlan
    """
    eps = as_positive_float(eps, "eps")
    core = check_core(core)
    chosen = chosen_method(method, X.shape[0], Q.shape[0], core)
    tree = _tree_plan(X, Q, theta) if chosen == "tree" else None
    return DipolePlan(chosen, eps, tree, core)


def _tree_plan(X, Q, theta):
    """A tree for ``X`` and ``Q``: the last one built for these sizes if nothing moved far since.

    The tree's lists are piecewise constant in the positions, and a template has many exact
    ties (rings of equal height) that a perturbation reorders; reusing the plan while the
    positions stay within ``PLAN_REUSE_TOL`` of the extent keeps the sum a smooth function
    over a gradient check's steps and a fit's small late steps (which also skip the build).
    """

    theta = check_theta(theta)
    key = (X.shape[0], Q.shape[0], theta)
    hit = _PLANS.get(key)
    if hit is not None:
        X0, Q0, tree = hit
        tol = PLAN_REUSE_TOL * max(float(np.ptp(X0, axis=0).max()), 1e-300)
        if np.abs(X - X0).max() <= tol and np.abs(Q - Q0).max() <= tol:
            return tree
    tree = DipoleTree(X, Q, theta)
    if len(_PLANS) >= 4:
        _PLANS.clear()
    _PLANS[key] = (X.copy(), Q.copy(), tree)
    return tree


def dipole_sum(X, M, Q, method: str = "auto", eps: float = DEFAULT_EPS, theta: float = DEFAULT_THETA,
               core: float = 0.0) -> np.ndarray:
    """``o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / (|x_s - q|^2 + core^2)^{3/2}`` at every query.

    Parameters
    ----------
    X : (S, 3) float ndarray
        Source positions.
    M : (S, 3) float ndarray
        Dipole moments.
    Q : (N, 3) float ndarray
        Query points.
    method : {"auto", "dense", "compiled", "fmm", "tree"}
    eps : float
        FMM precision (ignored by the other strategies).
    theta : float
        Opening angle of the tree code (ignored by the others).
    core : float
        Core radius in mm (0, the default: the Gauss kernel).

    Returns
    -------
    (N,) float ndarray
    """
    X, M, Q = _check(X, M, Q)
    return dipole_plan(X, Q, method, eps, theta, core).forward(X, M, Q)


def dipole_sum_vjp(X, M, Q, w, method: str = "auto", eps: float = DEFAULT_EPS, prune: float = 0.0,
                   theta: float = DEFAULT_THETA, core: float = 0.0):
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
    return dipole_plan(X, Q, method, eps, theta, core).vjp(X, M, Q, w)


def dipole_sum_points_vjp(X, M, Q, w, method: str = "auto", eps: float = DEFAULT_EPS,
                          theta: float = DEFAULT_THETA, core: float = 0.0) -> np.ndarray:
    """Gradient of ``<w, dipole_sum(X, M, Q)>`` with respect to the query points ``Q``.

    Notes
    -----
    ``d o(q) / d q = -1/(4 pi) sum_s J(x_s - q) m_s`` with ``J`` as in the module notes (the
    same kernel as the sources' adjoint, summed over sources instead of queries), so the
    pull-back is ``w_q`` times it. FMM3D gives it as the field of the dipoles at the
    targets.

    Returns
    -------
    (N, 3) float ndarray
    """
    X, M, Q = _check(X, M, Q)
    w = as_finite_array(w, "w", shape=(Q.shape[0],))
    eps = as_positive_float(eps, "eps")
    if Q.shape[0] == 0 or X.shape[0] == 0 or not np.any(w):
        return np.zeros_like(Q)
    return dipole_plan(X, Q, method, eps, theta, core).points_vjp(X, M, Q, w)


def tree_error(X, M, Q, w=None, theta: float = DEFAULT_THETA, core: float = 0.0) -> dict:
    """Relative errors of the tree code against the exact compiled direct sum.

    Returns
    -------
    dict
        ``value``: ``max|o_tree - o| / max|o|``; ``sources``, ``moments`` and ``points``: the
        same for the three gradients of ``<w, o>`` (Frobenius: ``|g_tree - g| / |g|``), with
        ``w`` standard normal (seed 0) unless given.
    """
    X = as_finite_array(X, "sources", shape=(None, 3))
    Q = as_points(Q, "points")
    w = np.random.default_rng(0).normal(size=Q.shape[0]) if w is None else w
    tree = DipoleTree(X, Q, theta)
    o, ot = dipole_sum(X, M, Q, "compiled", core=core), tree.forward(X, M, Q, core)
    exact = (*dipole_sum_vjp(X, M, Q, w, "compiled", core=core), dipole_sum_points_vjp(X, M, Q, w, "compiled", core=core))
    approx = (*tree.vjp(X, M, Q, w, core), tree.points_vjp(X, M, Q, w, core))
    out = {"value": float(np.abs(ot - o).max() / np.abs(o).max())}
    for name, a, b in zip(("sources", "moments", "points"), approx, exact):
        out[name] = float(np.linalg.norm(a - b) / np.linalg.norm(b))
    return out
