"""The RV free wall: its outer surface from the RV endocardium and a thickness field, and what fits it.

The RV's outer (epicardial) surface over the free wall is the endocardium moved out along its
area-weighted unit normals by a thickness that is zero on the septum (the LV's wall) and on the
basal plane (the valves), tapered over a few rings between them:

    W = V + (w * t)[:, None] * n(V),        t = t0 + B c

``w`` the free-wall weights (:func:`free_wall_weights`), ``t`` a smooth thickness field (mm): a
constant ``t0`` plus the first ``K`` non-constant harmonic fields ``B`` of the RV template (scaled
to one mm root-mean-square per unit). Where the labels show the RV myocardium (``--rv-myo V``),
:class:`RVWallBlock` makes ``(t0, c)`` unknowns of a last RV stage: the soft Dice of the wall (the
occupancy of ``W`` less that of ``V``) against the RV myocardium label, with the free wall's
thickness held within a plausible band by two MMA constraints (:class:`WallBandConstraint`).
Without that label the thickness is the band's centre, a prior.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dvs.losses import soft_dice_loss
from ..dvs.sampling import SampleSet
from ..geometry.vertices import vertex_normals, vertex_normals_vjp
from .template import REGION_RV_FREE

__all__ = ["TAPER_PASSES", "WALL_FIELDS", "BAND_SHARPNESS", "tapered", "free_wall_weights", "wall_surface",
           "thickness_fields", "RVWallBlock", "WallDataTerm", "WallBandConstraint", "soft_extreme"]

#: Neighbour-averaging passes that taper the free wall's weight to zero at the septum and base.
TAPER_PASSES = 3
#: Non-constant harmonic fields of the thickness (besides its mean).
WALL_FIELDS = 8
#: Sharpness (1/mm) of the band constraints' soft maximum and minimum: they bound the extreme thickness
#: conservatively, by at most ``log(n) / BAND_SHARPNESS`` mm.
BAND_SHARPNESS = 40.0


def tapered(F, target, zero) -> np.ndarray:
    """``target`` (per vertex) averaged with its neighbours :data:`TAPER_PASSES` times, held at 0 on ``zero``
    after every pass: the step between two regions spread over a few rings."""
    import igl

    A = igl.adjacency_matrix(np.ascontiguousarray(F, np.int64)).tocsr()
    deg = np.asarray(A.sum(axis=1)).ravel()
    w = np.array(target, float)
    for _ in range(TAPER_PASSES):
        w = 0.5 * w + 0.5 * (A @ w) / deg
        w[zero] = 0.0
    return w


def free_wall_weights(F, vertex_regions) -> np.ndarray:
    """``(n,)`` weights: 1 inside the free wall, 0 on the septum and the basal plane, tapered between."""
    free = np.asarray(vertex_regions) == REGION_RV_FREE
    return tapered(F, free.astype(float), ~free)


def wall_surface(V, F, weights, thickness) -> np.ndarray:
    """``W = V + (w t)[:, None] n(V)``: the RV's outer surface over the free wall (``V``'s connectivity)."""
    return V + (np.asarray(weights) * np.asarray(thickness))[:, None] * vertex_normals(V, F)


def thickness_fields(basis, n_fields: int = WALL_FIELDS) -> np.ndarray:
    """``(n, n_fields)`` smooth scalar fields on the RV template: its harmonic modes 1..n_fields (the
    constant mode 0 is the mean ``t0``), scaled to 1 mm root-mean-square."""
    U = np.asarray(basis.U[:, 1:n_fields + 1], float)
    return U / np.sqrt(np.mean(U**2, axis=0))


class RVWallBlock:
    """``W = V + (w t(x))[:, None] n(V)``, ``t = t0 + B c``: the RV's outer surface (``1 + K`` unknowns, mm).

    Reads the RV endocardium ``V``, writes ``W``.
    """

    name = "rv_wall"
    reads = "V"
    writes = "W"

    def __init__(self, F, weights, fields, t0: float, c=None, free: bool = True):
        self.F = np.asarray(F, np.int64)
        self.w = np.asarray(weights, float)
        self.B = np.asarray(fields, float)
        self.t0 = float(t0)
        self.c = np.zeros(self.B.shape[1]) if c is None else np.asarray(c, float).copy()
        self.free = free
        self.size = 1 + self.B.shape[1] if free else 0

    def x0(self) -> np.ndarray:
        return np.concatenate([[self.t0], self.c])

    def values(self, x):
        return (float(x[0]), np.asarray(x[1:], float)) if self.free else (self.t0, self.c)

    def thickness(self, x=None) -> np.ndarray:
        """``(n,)`` the thickness field ``t`` (mm) at ``x`` (default the stored values)."""
        t0, c = self.values(self.x0() if x is None else x)
        return t0 + self.B @ c

    def forward(self, x, V):
        return wall_surface(V, self.F, self.w, self.thickness(x))

    def pullback(self, x, V, G):
        """``dV = G + n_vjp((w t) G)`` and ``dt = w (G . n)``, so ``dt0 = sum(dt)``, ``dc = B^T dt``."""
        h = self.w * self.thickness(x)
        n = vertex_normals(V, self.F)
        dV = G + vertex_normals_vjp(V, self.F, h[:, None] * G)
        dt = self.w * np.sum(G * n, axis=1)
        g = np.concatenate([[dt.sum()], self.B.T @ dt]) if self.free else np.zeros(0)
        return g, dV

    def update(self, x) -> None:
        self.t0, self.c = self.values(x)
        self.c = np.array(self.c, float)


@dataclass(frozen=True)
class WallDataTerm:
    """Soft Dice of the RV free wall, the occupancy of ``W`` less that of ``V``, against the RV myocardium label.

    Notes
    -----
    ``o = o(W, P) - o(V, P)`` (the two surfaces share the septum and the base, where ``W = V``), so the
    loss's cotangent ``g`` on ``o`` reaches ``W`` as ``vjp_W(g)`` and ``V`` as ``-vjp_V(g)``.
    """

    samples: SampleSet
    occupancy: object
    F: np.ndarray
    reads = ("V", "W")

    def __call__(self, state):
        P = self.samples.points
        oW, vjp_W = self.occupancy.trusted_forward(state["W"], self.F, P)
        oV, vjp_V = self.occupancy.trusted_forward(state["V"], self.F, P)
        value, g = soft_dice_loss(oW - oV, self.samples.labels, self.samples.weights)
        return value, {"W": vjp_W(g), "V": -vjp_V(g)}


def soft_extreme(t, sharpness: float, largest: bool = True):
    """Smooth maximum (``largest``) or minimum of ``t``: ``(1/b) log sum exp(+-b t)``, and its gradient (softmax weights).

    The smooth maximum is at least the maximum and at most ``log(n) / b`` above it (the minimum alike
    below the minimum): a bound on it bounds the extreme itself.
    """
    s = 1.0 if largest else -1.0
    z = s * sharpness * np.asarray(t, float)
    m = z.max()
    e = np.exp(z - m)
    value = s * (m + np.log(e.sum())) / sharpness
    return float(value), e / e.sum()


@dataclass(frozen=True)
class WallBandConstraint:
    """``c <= 0``: the free wall's thickness at most ``bound`` (``upper``) or at least ``bound`` mm.

    On the vertices ``idx`` (the free wall proper, weight above one half), through the smooth extreme
    of :func:`soft_extreme`; reads the wall block's own unknowns.
    """

    block: RVWallBlock
    idx: np.ndarray
    bound: float
    upper: bool
    sharpness: float = BAND_SHARPNESS
    reads = ("rv_wall",)

    @property
    def name(self) -> str:
        return f"rv_wall{'<=' if self.upper else '>='}{self.bound:g}mm"

    def __call__(self, state):
        x = state["rv_wall"]
        t = self.block.thickness(x)[self.idx]
        v, p = soft_extreme(t, self.sharpness, largest=self.upper)
        dt = np.zeros(self.block.B.shape[0])
        dt[self.idx] = p
        dx = np.concatenate([[dt.sum()], self.block.B.T @ dt])
        return (v - self.bound, {"rv_wall": dx}) if self.upper else (self.bound - v, {"rv_wall": -dx})
