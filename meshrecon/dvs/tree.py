"""A tree code for the dipole sums: Barnes-Hut with second-order expansions, and its exact adjoint.

The quadratures sum ``o(q) = 1/(4 pi) sum_s <m_s, x_s - q> / |x_s - q|^3`` over all sources
(:mod:`meshrecon.dvs.dipoles`). A source node far from a query is summed through the Taylor
expansion of the kernel about the node's centre ``c`` (the mean of its sources) to second order
in the offsets ``d_s = x_s - c``, as libigl's fast winding number does for the value:

    sum_s <m_s, phi(R + d_s)> ~ T(R) = -[h_a M0_a + h_ab M1_ab + 1/2 h_abc M2_abc],

with ``phi(r) = r/|r|^3 = -grad(1/|r|)``, ``R = c - q``, ``h_a, h_ab, h_abc`` the derivatives of
``1/|R|`` and the node's moments ``M0_a = sum m_a``, ``M1_ab = sum m_a d_b``,
``M2_abc = sum m_a d_b d_c``. Near nodes are summed directly (the vectorised direct kernels).

**What is approximated, exactly.** A :class:`DipoleTree` is built from the source and query
positions: a binary tree over the sources (median splits, leaves of ``source_leaf``), one over
the queries whose leaves are the query *groups* (``query_leaf``), and, per group, the nodes it
sees far (the group lies farther than ``radius / theta`` from the node's centre) and the
leaves it sums directly. The node centres (the mean of each node's sources) and radii are
fixed when the plan is built. Evaluating the plan at sources, moments and queries
``(X, M, Q)`` recomputes the moments about those centres from ``X`` and ``M``; for a fixed
plan the result is a smooth function of ``(X, M, Q)``, and :meth:`vjp` and :meth:`points_vjp`
are its exact derivatives (gradient checks pass to rounding on the approximation).
:func:`meshrecon.dvs.dipoles.dipole_plan` reuses a plan while nothing moved more than
``PLAN_REUSE_TOL`` of the extent, and builds a new one otherwise: between plans the sum jumps
by the size of the approximation error.

**Adjoint.** With cotangents ``w_q`` and, per node, the kernel sums over the queries that
see it far, ``S1 = sum w h1``, ``S2 = sum w h2``, ``S3 = sum w h3`` and ``E = sum w dT/dR``
(accumulated from ``sum w/r^3``, ``sum w u/r^3``, ``sum w u/r^5``, ``sum w u u/r^5``,
``sum w u u u/r^7``: 23 numbers a node),

    dL/dm_s = -[S1 + S2 d_s + 1/2 S3(d_s, d_s)],
    dL/dx_s = dL/dd_s = -[S2 m_s + S3(m_s, ., d_s)],

since the centres are fixed by the plan (``dd_s/dx_s = I``). The pull-back to the queries is
``-w_q dT/dR`` (``dR/dq = -I``), which needs the fourth derivative of ``1/|R|`` contracted
with ``M2``; the closed forms are in ``_dipole_far.h``.

**Core.** With a regularised kernel (``core`` ``c``, :mod:`meshrecon.dvs.dipoles`) ``1/|R|`` is
read as ``1/sqrt(|R|^2 + c^2)``: its derivatives keep their form with ``|R|^2 + c^2`` in place of
``|R|^2`` (``phi`` depends on ``R`` through ``R.R`` only), so the same expansion, adjoint and
pull-back apply, evaluated there.

**Cost and accuracy.** Building is ``O(S log S + N log N)`` plus the lists; an evaluation is
``O(N log S)`` far terms plus the near pairs. The truncation error of a far node is of relative
order ``theta^3``; :func:`meshrecon.dvs.dipoles.tree_error` measures it against the exact direct sum.
"""

from __future__ import annotations

import ctypes
import weakref

import numpy as np

from .._validate import as_finite_array, as_points, as_positive_float
from .compiled import check_core, library as _library, soa as _soa

__all__ = ["DipoleTree", "DEFAULT_THETA", "check_theta"]

#: Default opening angle of the tree code (the note below).
DEFAULT_THETA = 0.3

# DEFAULT_THETA (0.3): a node is expanded when its radius is below theta times its distance
# to the query group; ``bench_occupancy.py`` reports the error it gives.
#: Sources a leaf holds at most, and queries a group.
SOURCE_LEAF = 8
QUERY_LEAF = 32
_THETA_RANGE = (1e-3, 0.9)


def _bind(lib):
    if getattr(lib, "_tree_bound", False):
        return lib
    dp, n, vp = np.ctypeslib.ndpointer(np.float64, flags="C_CONTIGUOUS"), ctypes.c_ssize_t, ctypes.c_void_p
    lib.mr_tree_build.argtypes = [dp] * 3 + [n] + [dp] * 3 + [n, ctypes.c_double, n, n]
    lib.mr_tree_build.restype = vp
    lib.mr_tree_free.argtypes = [vp]
    lib.mr_tree_free.restype = None
    lib.mr_tree_stats.argtypes = [vp, dp]
    lib.mr_tree_stats.restype = None
    c = ctypes.c_double  # the squared core radius, last
    lib.mr_tree_forward.argtypes = [vp] + [dp] * 10 + [c]
    lib.mr_tree_forward.restype = ctypes.c_int
    lib.mr_tree_points_vjp.argtypes = [vp] + [dp] * 11 + [c]
    lib.mr_tree_points_vjp.restype = ctypes.c_int
    lib.mr_tree_adjoint.argtypes = [vp] + [dp] * 12 + [c]
    lib.mr_tree_adjoint.restype = ctypes.c_int
    lib._tree_bound = True
    return lib


def _tree_library():
    lib = _library()
    if lib is None:
        raise RuntimeError("method='tree': the compiled dipole kernels (meshrecon.dvs._dipole_kernels) were not built "
                           "when meshrecon was installed (no C compiler?); reinstall with a C compiler "
                           "(pip install -e .) or use method='auto', 'dense' or 'fmm'")
    return _bind(lib)


def check_theta(theta) -> float:
    """``theta`` as a float in the accepted range, else a ValueError naming it."""
    theta = as_positive_float(theta, "theta")
    if not (_THETA_RANGE[0] <= theta <= _THETA_RANGE[1]):
        raise ValueError(f"theta: expected an opening angle in {_THETA_RANGE[0]}..{_THETA_RANGE[1]}, got {theta}")
    return theta


class DipoleTree:
    """A plan for the tree-code dipole sum of fixed source and query sets (see the module notes).

    Parameters
    ----------
    X : (S, 3) float ndarray
        Source positions the tree is built on.
    Q : (N, 3) float ndarray
        Query positions the groups are built on.
    theta : float
        Opening angle (accuracy): smaller is more accurate and slower.

    Examples
    --------
    >>> import numpy as np
    >>> from meshrecon.dvs.tree import DipoleTree
    >>> rng = np.random.default_rng(0)
    >>> X, M, Q = rng.normal(size=(500, 3)), rng.normal(size=(500, 3)), 5 * rng.normal(size=(2000, 3))
    >>> tree = DipoleTree(X, Q)
    >>> o = tree.forward(X, M, Q)
    >>> gX, gM = tree.vjp(X, M, Q, np.ones(2000))
    """

    def __init__(self, X, Q, theta: float = DEFAULT_THETA, source_leaf: int = SOURCE_LEAF,
                 query_leaf: int = QUERY_LEAF):
        X = as_finite_array(X, "sources", shape=(None, 3))
        Q = as_points(Q, "points")
        self.theta = check_theta(theta)
        for name, v in (("source_leaf", source_leaf), ("query_leaf", query_leaf)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name}: expected a positive integer, got {v!r}")
        if X.shape[0] == 0:
            raise ValueError("sources: expected at least one source, got none")
        self._lib = _tree_library()
        self.n_sources, self.n_points = X.shape[0], Q.shape[0]
        handle = self._lib.mr_tree_build(*_soa(X), X.shape[0], *_soa(Q), Q.shape[0], self.theta, int(source_leaf),
                                         int(query_leaf))
        if not handle:
            raise MemoryError(f"DipoleTree: out of memory building a plan for {X.shape[0]} sources and "
                              f"{Q.shape[0]} points")
        self._handle = ctypes.c_void_p(handle)
        self._finalizer = weakref.finalize(self, self._lib.mr_tree_free, self._handle)
        s = np.empty(5)
        self._lib.mr_tree_stats(self._handle, s)
        #: nodes, leaves, groups, far (group, node) pairs and directly summed source-point pairs.
        self.stats = {"nodes": int(s[0]), "leaves": int(s[1]), "groups": int(s[2]), "far_pairs": int(s[3]),
                      "near_pairs": int(s[4]), "direct_fraction": float(s[4]) / max(1, X.shape[0] * Q.shape[0])}

    def _args(self, X, M, Q):
        X = as_finite_array(X, "sources", shape=(self.n_sources, 3))
        M = as_finite_array(M, "moments", shape=(self.n_sources, 3))
        Q = as_finite_array(Q, "points", shape=(self.n_points, 3))
        return (*_soa(X), *_soa(M), *_soa(Q))

    def _check(self, rc, what):
        if rc != 0:
            raise MemoryError(f"DipoleTree.{what}: out of memory for {self.n_sources} sources and {self.n_points} points")

    def forward(self, X, M, Q, core: float = 0.0) -> np.ndarray:
        """The approximated ``o(q)``, (N,), at sources ``X``, moments ``M`` and queries ``Q``
        (``core``: the kernel's core radius in mm, see :mod:`meshrecon.dvs.dipoles`)."""
        out = np.empty(self.n_points)
        self._check(self._lib.mr_tree_forward(self._handle, *self._args(X, M, Q), out, _core2(core)), "forward")
        return out

    def vjp(self, X, M, Q, w, core: float = 0.0):
        """``(dX, dM)``, each (S, 3): the gradient of ``<w, forward(X, M, Q, core)>``."""
        args = self._args(X, M, Q)
        w = np.ascontiguousarray(as_finite_array(w, "w", shape=(self.n_points,)))
        ns = self.n_sources
        gX, gM = np.empty(3 * ns), np.empty(3 * ns)
        self._check(self._lib.mr_tree_adjoint(self._handle, *args, w, gX, gM, _core2(core)), "vjp")
        return gX.reshape(3, ns).T.copy(), gM.reshape(3, ns).T.copy()

    def points_vjp(self, X, M, Q, w, core: float = 0.0) -> np.ndarray:
        """(N, 3): the gradient of ``<w, forward(X, M, Q, core)>`` with respect to ``Q``."""
        args = self._args(X, M, Q)
        w = np.ascontiguousarray(as_finite_array(w, "w", shape=(self.n_points,)))
        out = np.empty(3 * self.n_points)
        self._check(self._lib.mr_tree_points_vjp(self._handle, *args, w, out, _core2(core)), "points_vjp")
        return out.reshape(3, -1).T.copy()


def _core2(core) -> float:
    return check_core(core) ** 2
