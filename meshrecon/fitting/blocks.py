"""Parameter blocks: the unknowns of a fit, each a slice of the optimisation vector.

A block owns ``size`` entries of the vector ``x`` that nlopt sees, scaled so that one unit
moves what it controls by about 1 mm. It maps its slice (and, for a block downstream of
another, that block's output) to what it controls, and pulls a cotangent back:

    out = block.forward(x_b, upstream)
    g_b, g_upstream = block.pullback(x_b, upstream, cotangent_of_out)

A block whose ``free`` is false keeps its values: it is still evaluated (and still pulls
cotangents back to what it reads), but owns no slice of ``x``.

The blocks of a fit, and what they produce:

* :class:`ModesBlock` -> ``Y``, the template-frame shape ``V0 + U Phi`` (GHD, paper eq. 1);
* :class:`BaseBlock` -> ``Y``, the shape with its basal rim tilted and lifted (reads ``Y``);
* :class:`PoseBlock` -> ``V``, the similarity ``s R(q) Y + t`` of the shape;
* :class:`VerticesBlock` -> ``V``, the vertex positions themselves (the Coord baseline);
* :class:`ShiftsBlock` -> ``P``, the sample points moved back by per-slice in-plane shifts.

:class:`meshrecon.fitting.objective.Objective` chains them with the terms.
"""

from __future__ import annotations

import numpy as np

from ..ghd.harmonics import HarmonicBasis
from ..ghd.model import similarity, similarity_vjp

__all__ = ["ModesBlock", "BaseBlock", "PoseBlock", "VerticesBlock", "ShiftsBlock"]


class PoseBlock:
    """``V = s R(q) Y + t``: quaternion, scale and translation (8 unknowns).

    ``x = [k q, k s, t]`` with ``k`` the heart's radius in mm, so that a unit step of the
    quaternion or scale moves the surface by about 1 mm, like a unit of ``t``.
    """

    name = "pose"
    reads = "Y"
    writes = "V"

    def __init__(self, q, s: float, t, radius_mm: float, free: bool = True):
        self.q, self.s, self.t = np.asarray(q, float).copy(), float(s), np.asarray(t, float).copy()
        self.k = max(float(radius_mm), 1.0)
        self.free = free
        self.size = 8

    def x0(self) -> np.ndarray:
        return np.concatenate([self.q * self.k, [self.s * self.k], self.t])

    def values(self, x):
        """``(q, s, t)`` at ``x`` (the stored values when the block is not free)."""
        if not self.free:
            return self.q, self.s, self.t
        return x[:4] / self.k, float(x[4] / self.k), x[5:8]

    def forward(self, x, Y):
        return similarity(Y, *self.values(x))

    def pullback(self, x, Y, G):
        q, s, _ = self.values(x)
        dY, dq, ds, dt = similarity_vjp(Y, q, s, G)
        return np.concatenate([dq / self.k, [ds / self.k], dt]), dY

    def update(self, x) -> None:
        """Keep the values at ``x`` (the quaternion normalised)."""
        q, s, t = self.values(x)
        self.q, self.s, self.t = q / np.linalg.norm(q), float(s), np.array(t, float)


class ModesBlock:
    """``Y = V0 + U Phi``: the first ``K`` GHD modes free, the others held.

    ``x = Phi[:K] / c`` with ``c = sqrt(n)``: the basis is orthonormal, so one unit of ``x``
    moves the vertices by about 1 mm root-mean-square.
    """

    name = "modes"
    reads = None
    writes = "Y"

    def __init__(self, basis: HarmonicBasis, phi, n_free: int, free: bool = True):
        self.basis = basis
        self.phi = np.asarray(phi, float).copy()
        self.K = int(n_free) if free else 0
        self.c = float(np.sqrt(basis.n_vertices))
        self.free = free and self.K > 0
        self.size = 3 * self.K

    def x0(self) -> np.ndarray:
        return self.phi[: self.K].ravel() / self.c

    def values(self, x) -> np.ndarray:
        """The ``(n_modes, 3)`` coefficients at ``x``."""
        if not self.free:
            return self.phi
        phi = self.phi.copy()
        phi[: self.K] = self.c * np.reshape(x, (self.K, 3))
        return phi

    def forward(self, x, _=None):
        return self.basis.V0 + self.basis.U @ self.values(x)

    def pullback(self, x, _, G):
        if not self.free:
            return np.zeros(0), None
        return self.c * (self.basis.U.T @ G)[: self.K].ravel(), None

    def update(self, x) -> None:
        self.phi = self.values(x)


class BaseBlock:
    """``Y' = Y + sum_k x_k B_k``: the basal rim lifted and tilted (3 unknowns, mm at the rim).

    ``B`` (3, n, 3) are the fields of :func:`meshrecon.fitting.base_rim.base_field`: a lift
    ``x_0 + x_1 x/R + x_2 y/R`` along the template's long axis, tapering to zero towards the
    apex. Linear and independent of ``Y``: the cotangent of ``Y'`` passes through to ``Y``.
    """

    name = "base"
    reads = "Y"
    writes = "Y"

    def __init__(self, field, lift, free: bool = True):
        self.B = np.asarray(field, float)
        self.lift = np.asarray(lift, float).copy()
        self.free = free
        self.size = self.B.shape[0] if free else 0

    def x0(self) -> np.ndarray:
        return self.lift.copy()

    def values(self, x) -> np.ndarray:
        return np.asarray(x, float) if self.free else self.lift

    def forward(self, x, Y):
        return Y + np.tensordot(self.values(x), self.B, axes=1)

    def pullback(self, x, Y, G):
        g = np.tensordot(self.B, G, axes=([1, 2], [0, 1])) if self.free else np.zeros(0)
        return g, G

    def update(self, x) -> None:
        self.lift = self.values(x).copy()


class VerticesBlock:
    """``V = x``: every vertex free, in mm (the paper's vertex-wise "Coord" baseline)."""

    name = "vertices"
    reads = None
    writes = "V"

    def __init__(self, V, free: bool = True):
        self.V = np.asarray(V, float).copy()
        self.free = free
        self.size = self.V.size

    def x0(self) -> np.ndarray:
        return self.V.ravel().copy()

    def forward(self, x, _=None):
        return np.reshape(x, self.V.shape) if self.free else self.V

    def pullback(self, x, _, G):
        return (G.ravel() if self.free else np.zeros(0)), None

    def update(self, x) -> None:
        self.V = self.forward(x)


class ShiftsBlock:
    """``P = P0 - shift(slice)``: an in-plane translation (mm) per shifted image slice.

    A slice's *shift* is how far its content was displaced from where its header puts it
    (breath-hold misregistration); its points are moved back by it.

    Parameters
    ----------
    points : (N, 3) float ndarray
        Sample points as the headers place them.
    slice_ids : (N,) int ndarray
        Each point's slice (index into ``axes``).
    axes : (S, 2, 3) float ndarray
        Two orthonormal in-plane directions of every slice (world).
    shifted : (S,) bool ndarray
        Which slices move (the others are references: long-axis images, slices without
        myocardium).
    shifts : (S, 2) float ndarray, optional
        Starting shifts in the slices' own axes (mm; default zero).
    groups : (S,) int ndarray, optional
        Gauge: the shifts of the shifted slices of each group (e.g. of one stack without a
        reference) have no component along ``gauge`` (by default their mean is zero), so
        they cannot trade places with the pose. ``-1``: no constraint. The constraint is
        built into the map: ``shift = C x`` with ``C`` the orthogonal projection.
    gauge : (S, g) float ndarray, optional
        Per-slice columns the shifts of a group are made orthogonal to (default: ones, the
        mean; ones and the slice height also remove the linear trend, a tilt).

    ``x`` holds the two in-plane components of every shifted slice, in mm.
    """

    name = "shifts"
    reads = None
    writes = "P"

    def __init__(self, points, slice_ids, axes, shifted, shifts=None, groups=None, gauge=None, free: bool = True):
        self.P0 = np.asarray(points, float)
        self.sid = np.asarray(slice_ids, np.int64)
        self.axes = np.asarray(axes, float)
        self.shifted = np.asarray(shifted, bool)
        self.index = np.flatnonzero(self.shifted)
        S = self.axes.shape[0]
        self.shifts = np.zeros((S, 2)) if shifts is None else np.asarray(shifts, float).copy()
        g = np.full(S, -1) if groups is None else np.asarray(groups, np.int64)
        # centring matrix of the gauge over the shifted slices: shift = C x
        gi = g[self.index]
        B = np.ones((S, 1)) if gauge is None else np.asarray(gauge, float).reshape(S, -1)
        C = np.eye(self.index.size)
        for grp in np.unique(gi[gi >= 0]):
            m = np.flatnonzero(gi == grp)
            Q, _ = np.linalg.qr(B[self.index[m]])
            C[np.ix_(m, m)] -= Q @ Q.T
        self.C = C
        self.free = free and self.index.size > 0
        self.size = 2 * self.index.size if self.free else 0

    def x0(self) -> np.ndarray:
        return self.shifts[self.index].ravel().copy()

    def values(self, x) -> np.ndarray:
        """``(S, 2)`` shifts of every slice at ``x`` (zero for the reference slices)."""
        if not self.free:
            return self.shifts
        out = self.shifts.copy()
        out[self.index] = self.C @ np.reshape(x, (-1, 2))
        return out

    def world(self, x) -> np.ndarray:
        """``(S, 3)`` world translations of every slice."""
        d = self.values(x)
        return d[:, :1] * self.axes[:, 0] + d[:, 1:] * self.axes[:, 1]

    def forward(self, x, _=None):
        return self.P0 - self.world(x)[self.sid]

    def pullback(self, x, _, G):
        if not self.free:
            return np.zeros(0), None
        S = self.axes.shape[0]
        per_slice = np.stack([np.bincount(self.sid, weights=G[:, k], minlength=S) for k in range(3)], axis=1)
        g = -np.einsum("sk,sak->sa", per_slice, self.axes)  # d P / d shift = -axes
        return (self.C.T @ g[self.index]).ravel(), None

    def update(self, x) -> None:
        self.shifts = self.values(x)
