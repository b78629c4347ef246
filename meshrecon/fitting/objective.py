"""The objective of a fit: blocks chained into vertices and points, a sum of terms, one pull-back.

Every term reads named quantities of the current state and returns ``value, cotangents``
(a dict from the names it read to the gradients of its value with respect to them):

* ``"V"`` the vertices, ``"P"`` the sample points (from the blocks),
* a block's name (``"modes"``, ``"shifts"``, ...) for its own slice of ``x`` (priors).

:class:`Objective` evaluates, for an optimisation vector ``x``, every block in the dependency order of
what it declares it ``reads`` and ``writes`` (:func:`chain_order`; a fit's blocks give)

    Y = modes(x_modes);  Y = base(x_base, Y);  V = pose(x_pose, Y)  (or V = vertices(x_vertices));  P = shifts(x_shifts)
    f = sum_terms term(V, P, x_blocks)

and assembles the gradient by the chain rule, by hand, in one place (:meth:`Objective.gradient`): the
blocks in reverse order, each pulling back the cotangent of what it wrote to its own slice and to
what it read,

    g_pose, dY = pose.pullback(x_pose, Y, df/dV);   g_base, dY = base.pullback(x_base, Y, dY)
    g_modes = modes.pullback(x_modes, dY) + df/dx_modes
    g_shifts = shifts.pullback(x_shifts, df/dP) + df/dx_shifts

A new block is added by declaring ``name``, ``reads``, ``writes`` and its forward and pull-back
(:meth:`Objective.of_blocks`); a new term by reading named quantities and returning their cotangents.

Constraints have the same shape and the sign convention of the optimiser adapter:
``c(x) <= 0`` is feasible (:class:`meshrecon.fitting.optimize.Constraint`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dvs.losses import soft_dice_loss
from ..dvs.sampling import SampleSet
from ..geometry.vertices import largest_displacement
from .precompute import TemplatePre
from .terms import (
    angle_quality_penalty,
    cavity_volume,
    cavity_volume_penalty,
    closest_thickness,
    laplacian_term,
    min_thickness_constraint,
    plane_height_penalty,
    thickness_penalty,
    volume_term,
)

#: Softness (mm) of the minimum-thickness penalty's hinge in a fit.
THICKNESS_SOFTNESS_MM = 0.5

__all__ = [
    "THICKNESS_SOFTNESS_MM",
    "DataTerm",
    "CavityDataTerm",
    "ThicknessTerm",
    "CavityVolumeTerm",
    "IncompressibilityTerm",
    "ModePriorTerm",
    "AngleQualityTerm",
    "ShiftPriorTerm",
    "BasePriorTerm",
    "RimHeightTerm",
    "SmoothnessTerm",
    "MinThicknessConstraint",
    "CavityBoundConstraint",
    "Objective",
    "chain_order",
]


@dataclass(frozen=True)
class DataTerm:
    """Soft Dice (paper section 3.2) of an occupancy of the sample points against their labels.

    Reads the sample points ``P`` from the state when a shifts block moves them, else
    ``samples.points``; pulls a cotangent back to them only when they vary with ``x``
    (``"P"`` in ``state["varying"]``; a state without that entry is taken to vary in all).
    """

    samples: SampleSet
    occupancy: object
    F: np.ndarray
    reads = ("V", "P")

    def __call__(self, state):
        value, dV, dP = _soft_dice(self.occupancy, state["V"], self.F, self.samples, self.samples.labels, state)
        return value, ({"V": dV} if dP is None else {"V": dV, "P": dP})


def _soft_dice(occupancy, V, F, samples: SampleSet, labels, state):
    """Soft Dice of ``occupancy`` of the mesh ``(V, F)`` at the state's points (``state["P"]``, else the
    samples') against ``labels``, and its cotangents ``dV`` and ``dP`` (None unless the points vary)."""
    P = state.get("P")
    o, vjp = occupancy._forward(V, F, samples.points if P is None else P)
    value, g = soft_dice_loss(o, labels, samples.weights)
    if P is not None and "P" in state.get("varying", ("P",)):
        dV, dP = vjp(g, points=True)
        return value, dV, dP
    return value, vjp(g), None


@dataclass(frozen=True)
class CavityDataTerm:
    """``weight *`` soft Dice of the closed cavity (endocardium and its basal cap) against the cavity label.

    The same sample points as the myocardium's :class:`DataTerm` (moved by the same slice
    shifts), labelled 1 where their label value is ``labels`` (:func:`cavity_labels`). The
    myocardium's labels alone leave the cavity's basal cap free to sit below the valve plane
    (the wall's top) and the endocardium free to move within the wall's band; the cavity label
    fixes both.

    Notes
    -----
    ``V_c = C(V)`` (:meth:`meshrecon.lv.template.CavityPre.vertices`: the endocardial vertices
    and the cap centre, the mean of the basal ring), so ``dV = C^T dV_c``
    (:meth:`~meshrecon.lv.template.CavityPre.vertices_vjp`).
    """

    samples: SampleSet
    labels: np.ndarray
    occupancy: object
    cavity: object
    weight: float
    reads = ("V", "P")

    def __call__(self, state):
        V, w = state["V"], self.weight
        value, dVc, dP = _soft_dice(self.occupancy, self.cavity.vertices(V), self.cavity.faces, self.samples,
                                    self.labels, state)
        cot = {"V": w * self.cavity.vertices_vjp(dVc, V.shape[0])}
        if dP is not None:
            cot["P"] = w * dP
        return w * value, cot


def cavity_labels(samples: SampleSet, value: int) -> np.ndarray:
    """1.0 where a sample point's label value is the cavity's ``value``, else 0.0 (needs ``samples.values``)."""
    if samples.values is None:
        raise ValueError("samples: the cavity term needs every point's label value (sample_labels records it)")
    return (samples.values == int(value)).astype(np.float64)


@dataclass(frozen=True)
class ThicknessTerm:
    """``weight *`` :func:`meshrecon.fitting.terms.thickness_penalty` (minimum wall thickness, eq. 6).

    The penalty is exactly zero while every endocardial vertex is ``min_mm + softness`` or more
    from the epicardium. The term remembers the smallest such distance at a reference mesh;
    while the mesh has moved by at most ``delta`` since, every distance has shrunk by at most
    ``2 delta`` (both surfaces moved), so if the smallest minus ``2 delta`` still clears the
    margin, the value and gradient are zero without a search. Otherwise it searches, and the
    current mesh becomes the reference.
    """

    pre: TemplatePre
    min_mm: float
    weight: float
    _ref: dict = field(default_factory=dict, compare=False, repr=False)
    reads = ("V",)

    def __call__(self, state):
        V = state["V"]
        ref, clear = self._ref, self.min_mm + THICKNESS_SOFTNESS_MM
        if ref and ref["V"].shape == V.shape:
            delta = largest_displacement(V, ref["V"])
            if ref["d_min"] - 2.0 * delta >= clear:
                return 0.0, {"V": np.zeros_like(V)}
        d_near = closest_thickness(V, self.pre.thickness)
        ref.update(V=np.array(V, copy=True), d_min=float(d_near.min()))
        v, g = thickness_penalty(V, self.pre.thickness, self.min_mm, THICKNESS_SOFTNESS_MM, d_near=d_near)
        return self.weight * v, {"V": self.weight * g}


@dataclass(frozen=True)
class CavityVolumeTerm:
    """Soft cavity-volume bounds: :func:`meshrecon.fitting.terms.cavity_volume_penalty`."""

    pre: TemplatePre
    bounds_ml: tuple
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = cavity_volume_penalty(state["V"], self.pre.template, self.bounds_ml, self.weight, self.pre.cavity)
        return v, {"V": g}


@dataclass(frozen=True)
class IncompressibilityTerm:
    """Weak incompressibility: the wall volume held to a target (paper eq. 9,
    :func:`meshrecon.fitting.terms.volume_term`), e.g. every frame's to the end-diastolic fit's."""

    pre: TemplatePre
    target_ml: float
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = volume_term(state["V"], self.pre.F, self.target_ml, self.weight)
        return v, {"V": g}


@dataclass(frozen=True)
class ModePriorTerm:
    """Tikhonov shape prior ``weight * |x_modes|^2`` over every mode but the constant one.

    ``x_modes`` is in units of 1 mm RMS displacement, so this is ``weight`` times the
    squared RMS displacement (mm^2) the modes make.
    """

    weight: float
    reads = ("modes",)

    def __call__(self, state):
        x = state["modes"]
        mask = np.ones_like(x)
        mask[:3] = 0.0  # mode 0 (the constant vector) is a translation: no prior
        return self.weight * float(np.sum(mask * x * x)), {"modes": 2.0 * self.weight * mask * x}


@dataclass(frozen=True)
class AngleQualityTerm:
    """``weight *`` :func:`meshrecon.fitting.terms.angle_quality_penalty`: corner angles kept good."""

    F: np.ndarray
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = angle_quality_penalty(state["V"], self.F, weight=self.weight)
        return v, {"V": g}


@dataclass(frozen=True)
class ShiftPriorTerm:
    """Gaussian prior on the slice shifts: ``weight * sum_j (x_j - c_j)^2 / sigma_j^2`` (mm).

    The negative log of independent normal shifts of standard deviation ``sigma`` about
    ``centre`` (default 0: the header's position), up to the factor ``2 weight`` that puts it
    on the scale of the (dimensionless) Dice loss. ``sigma_mm`` and ``centre`` are scalars or
    one value per entry of the shifts block (two per shifted slice): a slice whose shift the
    plane crossings measured is held near that measurement (:mod:`meshrecon.fitting.crossings`).
    """

    sigma_mm: object
    weight: float
    centre: object = 0.0
    reads = ("shifts",)

    def __call__(self, state):
        d = state["shifts"] - np.asarray(self.centre, float)
        k = self.weight / np.asarray(self.sigma_mm, float) ** 2
        return float(np.sum(k * d * d)), {"shifts": 2.0 * k * d}


@dataclass(frozen=True)
class BasePriorTerm:
    """Gaussian prior on the basal rim's lift: ``weight * |x_base - centre|^2 / sigma^2`` (mm).

    Holds the rim near the base plane the labels show (``centre``) where the data say
    little (a short-axis stack alone does not image the base's tilt).
    """

    centre: np.ndarray
    sigma_mm: float
    weight: float
    reads = ("base",)

    def __call__(self, state):
        d = state["base"] - self.centre
        k = self.weight / self.sigma_mm**2
        return k * float(d @ d), {"base": 2.0 * k * d}


@dataclass(frozen=True)
class RimHeightTerm:
    """Prior on the basal rim's mean height above the labels' base plane (world mm):
    ``weight * h^2 / sigma^2`` (:func:`meshrecon.fitting.terms.plane_height_penalty`).

    Where no input shows the base (a short-axis stack whose top slice holds the wall all round),
    the base lies somewhere above that slice; this holds the rim where it is expected
    (:attr:`meshrecon.fitting.base_plane.BasePlane.unseen`) instead of wherever the similarity
    and the modes happen to leave the unseen part of the template.
    """

    rim: np.ndarray
    centre: np.ndarray
    normal: np.ndarray
    sigma_mm: float
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = plane_height_penalty(state["V"], self.rim, self.centre, self.normal, self.sigma_mm, self.weight)
        return v, {"V": g}


@dataclass(frozen=True)
class SmoothnessTerm:
    """Laplacian smoothness of the displacement from ``V0`` (the Coord baseline's regulariser)."""

    pre: TemplatePre
    V0: np.ndarray
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = laplacian_term(state["V"], self.pre.F, self.V0, weight=self.weight, L=self.pre.laplacian)
        return v, {"V": g}


@dataclass(frozen=True)
class MinThicknessConstraint:
    """``t_min - softmin(thickness) <= 0`` (:func:`meshrecon.fitting.terms.min_thickness_constraint`)."""

    pre: TemplatePre
    min_mm: float
    reads = ("V",)

    @property
    def name(self) -> str:
        return f"min_thickness>={self.min_mm:g}mm"

    def __call__(self, state):
        v, g = min_thickness_constraint(state["V"], self.pre.thickness, self.min_mm)
        return v, {"V": g}


@dataclass(frozen=True)
class CavityBoundConstraint:
    """``sign * (vol - bound) / bound <= 0``: the cavity at least (sign -1) or at most (+1) ``bound_ml``."""

    pre: TemplatePre
    bound_ml: float
    sign: float
    reads = ("V",)

    @property
    def name(self) -> str:
        return f"cavity{'>=' if self.sign < 0 else '<='}{self.bound_ml:g}ml"

    def __call__(self, state):
        b = 1000.0 * self.bound_ml
        v, g = cavity_volume(state["V"], self.pre.template, self.pre.cavity)
        return self.sign * (v - b) / b, {"V": (self.sign / b) * g}


def chain_order(blocks) -> list:
    """``blocks`` in the dependency order of what they read and write (stable otherwise).

    For every named quantity, its producer (a block writing it from something else, or from nothing)
    runs first, then the blocks that rewrite it in place (reading and writing the same name, e.g. the
    basal rim's block on ``Y``) in the order given, then the blocks that read it to write something
    else. Pull-backs run in the reverse order.

    Raises
    ------
    ValueError
        If a block reads a quantity no block writes, two blocks produce the same quantity, or the
        declarations form a cycle.
    """
    blocks = [b for b in blocks if b is not None]
    producers = {}
    for b in blocks:
        if b.reads != b.writes:
            if b.writes in producers:
                raise ValueError(f"blocks {producers[b.writes].name!r} and {b.name!r} both produce {b.writes!r}")
            producers[b.writes] = b
    after = {id(b): set() for b in blocks}  # id(b) -> ids of the blocks that must run before b
    for b in blocks:
        if b.reads is None:
            continue
        if b.reads not in producers:
            raise ValueError(f"block {b.name!r} reads {b.reads!r}, which no block writes")
        after[id(b)].add(id(producers[b.reads]))
        rewriters = [r for r in blocks if r.reads == r.writes == b.reads]
        if b.reads == b.writes:  # a rewriter: after the producer and the rewriters given before it
            after[id(b)] |= {id(r) for r in rewriters[:rewriters.index(b)]}
        else:  # a reader: after every rewrite
            after[id(b)] |= {id(r) for r in rewriters}
    out, done = [], set()
    while len(out) < len(blocks):
        ready = [b for b in blocks if id(b) not in done and after[id(b)] <= done]
        if not ready:
            raise ValueError("blocks: their reads and writes form a cycle: "
                             + ", ".join(b.name for b in blocks if id(b) not in done))
        out.append(ready[0])
        done.add(id(ready[0]))
    return out


class Objective:
    """``f(x), df/dx`` of blocks and terms (see the module notes); what the optimiser sees.

    The blocks run in the dependency order of their ``reads`` / ``writes`` (:func:`chain_order`),
    each writing a named quantity (``Y``, ``V``, ``P``, ...) of the state the terms read, and pull
    cotangents back in the reverse order: nothing here knows which blocks a fit has.

    Parameters
    ----------
    shape : ModesBlock or VerticesBlock
        Produces ``Y`` (modes: then ``pose`` is required) or ``V`` (vertices).
    pose : PoseBlock or None
    terms : sequence of terms
    shifts : ShiftsBlock or None
        Moves the sample points (then the data term reads ``P``).
    base : BaseBlock or None
        Tilts and lifts the basal rim of ``Y`` (with ``pose`` only).
    """

    def __init__(self, shape, pose, terms, shifts=None, base=None):
        self._setup([shape, base if pose is not None else None, pose, shifts], terms)

    @classmethod
    def of_blocks(cls, blocks, terms) -> "Objective":
        """The objective of any blocks that declare ``name``, ``reads``, ``writes``, ``free``, ``size``,
        ``x0``, ``forward``, ``pullback`` and ``update`` (:mod:`meshrecon.fitting.blocks`)."""
        obj = cls.__new__(cls)
        obj._setup(blocks, terms)
        return obj

    def _setup(self, blocks, terms):
        self.terms = list(terms)
        self.blocks = chain_order(blocks)
        self.named = {b.name: b for b in self.blocks}
        self.slices, k = {}, 0
        for b in self.blocks:
            if b.free:
                self.slices[b.name] = slice(k, k + b.size)
                k += b.size
        self.size = k
        # what varies with x: the outputs of free blocks and of the blocks downstream of them
        self._varies = {}
        varying = set()
        for b in self.blocks:
            self._varies[b.name] = b.free or (b.reads in varying)
            if self._varies[b.name]:
                varying.add(b.writes)
        self.varying = frozenset(varying)

    @property
    def shifts(self):
        """The slice-shift block, or None (what the cycle's shared shifts map across frames)."""
        return self.named.get("shifts")

    def x0(self) -> np.ndarray:
        return np.concatenate([b.x0() for b in self.blocks if b.free] or [np.zeros(0)])

    def part(self, x, block) -> np.ndarray:
        """The slice of ``x`` that ``block`` owns (empty if it is not free)."""
        sl = self.slices.get(block.name)
        return x[sl] if sl is not None else np.zeros(0)

    def state(self, x) -> dict:
        """Every named quantity at ``x``: each block's output (``Y``, ``V``, ``P``, ...) and its slice of ``x``;
        ``inputs`` holds what each block read (its pull-back needs it)."""
        s = {b.name: self.part(x, b) for b in self.blocks}
        inputs = {}
        for b in self.blocks:
            inputs[b.name] = s[b.reads] if b.reads is not None else None
            s[b.writes] = b.forward(s[b.name], inputs[b.name])
        s["inputs"] = inputs
        s["varying"] = set(self.varying)
        return s

    def _sum(self, terms, s):
        value, cot = 0.0, {}
        for term in terms:
            v, c = term(s)
            value += v
            for name, g in c.items():
                cot[name] = cot[name] + g if name in cot else g
        return value, cot

    def gradient(self, x, s, cot) -> np.ndarray:
        """Pull the cotangents ``cot`` of the named quantities back to ``x`` (the chain rule): through the
        blocks in reverse order, each consuming the cotangent of what it wrote and adding to that of what
        it read; then the terms on a block's own slice (priors)."""
        g = np.zeros(self.size)
        cot = dict(cot)
        for b in reversed(self.blocks):
            G = cot.pop(b.writes, None)
            if G is None or not self._varies[b.name]:
                continue  # nothing reaches it, or nothing upstream of it is free
            g_b, G_in = b.pullback(s[b.name], s["inputs"][b.name], G)
            if b.free:
                g[self.slices[b.name]] += g_b
            if b.reads is not None:
                cot[b.reads] = cot[b.reads] + G_in if b.reads in cot else G_in
        for b in self.blocks:  # terms on a block's own parameters (priors)
            if b.free and b.name in cot:
                g[self.slices[b.name]] += cot[b.name]
        return g

    def evaluate(self, x):
        """``(value, state, cotangents)`` at ``x``: the forward half of :meth:`__call__`, for callers that
        add cotangents of their own (terms coupling several objectives) before :meth:`gradient`."""
        s = self.state(x)
        value, cot = self._sum(self.terms, s)
        return value, s, cot

    def __call__(self, x):
        value, s, cot = self.evaluate(x)
        return value, self.gradient(x, s, cot)

    def constraint(self, term):
        """``c(x), dc/dx`` of a constraint term, for :class:`meshrecon.fitting.optimize.Constraint`."""

        def c(x):
            s = self.state(x)
            value, cot = self._sum([term], s)
            return value, self.gradient(x, s, cot)

        return c

    def update(self, x) -> None:
        """Store the blocks' values at ``x`` (the start of the next stage)."""
        for b in self.blocks:
            if b.free:
                b.update(self.part(x, b))
