"""The data terms: soft Dice (paper section 3.2) of the occupancy at the sample points against their labels."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...dvs.losses import soft_dice_loss
from ...dvs.sampling import SampleSet

__all__ = ["DataTerm", "CavityDataTerm", "cavity_labels"]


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
    o, vjp = occupancy.trusted_forward(V, F, samples.points if P is None else P)
    value, g = soft_dice_loss(o, labels, samples.weights)
    if P is not None and "P" in state.get("varying", ("P",)):
        dV, dP = vjp(g), vjp.to_points(g)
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
    ``V_c = C(V)`` (:meth:`meshrecon.lv.cavity.CavityPre.vertices`: the endocardial vertices
    and the cap centre, the mean of the basal ring), so ``dV = C^T dV_c``
    (:meth:`~meshrecon.lv.cavity.CavityPre.vertices_vjp`).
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


def data_terms(ctx):
    """The myocardium's soft Dice, every stage."""
    return [DataTerm(ctx.samples, ctx.occupancy(), ctx.pre.F)], []


def cavity_data_terms(ctx):
    """The cavity label's soft Dice (``options.cavity_weight`` > 0, with free modes and a cavity label)."""
    o = ctx.options
    if not (ctx.has_modes and o.cavity is not None and o.cavity_weight > 0 and ctx.pre.cavity is not None):
        return [], []
    yc = cavity_labels(ctx.samples, o.cavity)
    if not yc.any():
        return [], []
    return [CavityDataTerm(ctx.samples, yc, ctx.occupancy(), ctx.pre.cavity, o.cavity_weight)], []
