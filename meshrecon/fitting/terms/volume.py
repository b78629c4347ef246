"""Volumes: the wall's (weak incompressibility, paper eq. 9) and the cavity's (bounds).

The math (``value, dV = f(V, ...)``) and the stage terms built on it: the cavity's bounds are a soft
penalty of every stage with L-BFGS; with MMA, constraints of every stage with free modes that starts
inside them, the penalty of one that does not, and neither in the similarity's stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_positive_float
from ...geometry import enclosed_volume, enclosed_volume_vjp
from ...lv.template import Template
from ...lv.cavity import CavityPre, cavity_precompute

__all__ = ["volume_term", "cavity_volume", "cavity_volume_penalty", "CavityVolumeTerm", "CavityBoundConstraint",
           "IncompressibilityTerm"]


def volume_term(V, F, target_ml: float, weight: float = 1.0):
    """``weight * ((vol - target) / target)^2`` of the enclosed volume (paper eq. 9)."""
    target = as_positive_float(target_ml, "target_ml") * 1000.0
    vol = enclosed_volume(V, F)
    r = (vol - target) / target
    return float(weight * r * r), enclosed_volume_vjp(V, F, 2.0 * weight * r / target)


def cavity_volume(V, template: Template, pre: CavityPre | None = None):
    """Cavity volume (mm^3) of a fit with the template's connectivity, and its gradient.

    ``pre`` is the template's :func:`meshrecon.lv.cavity.cavity_precompute` (built here
    if not given; a fit builds it once).
    """
    pre = cavity_precompute(template) if pre is None else pre
    Vc = pre.vertices(np.asarray(V, float))
    vol = enclosed_volume(Vc, pre.faces)
    return vol, pre.vertices_vjp(enclosed_volume_vjp(Vc, pre.faces), np.shape(V)[0])


def cavity_volume_penalty(V, template: Template, bounds_ml, weight: float = 1.0, pre: CavityPre | None = None):
    """``weight * e^2`` with ``e`` the relative excess of the cavity volume outside ``bounds_ml``.

    ``e = (low - vol) / low`` below the band, ``(vol - high) / high`` above it, 0 inside:
    a soft version of the MMA constraints ``low <= vol <= high`` (continuously
    differentiable; its gradient vanishes inside the band).
    """
    lo, hi = (1000.0 * float(b) for b in bounds_ml)
    vol, vg = cavity_volume(V, template, pre)
    if lo <= vol <= hi:
        return 0.0, np.zeros_like(vg)
    e, de = ((lo - vol) / lo, -1.0 / lo) if vol < lo else ((vol - hi) / hi, 1.0 / hi)
    return float(weight * e * e), (2.0 * weight * e * de) * vg


@dataclass(frozen=True)
class CavityVolumeTerm:
    """Soft cavity-volume bounds: :func:`meshrecon.fitting.terms.cavity_volume_penalty`."""

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
    bounds_ml: tuple
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = cavity_volume_penalty(state["V"], self.pre.template, self.bounds_ml, self.weight, self.pre.cavity)
        return v, {"V": g}


@dataclass(frozen=True)
class CavityBoundConstraint:
    """``sign * (vol - bound) / bound <= 0``: the cavity at least (sign -1) or at most (+1) ``bound_ml``."""

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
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


@dataclass(frozen=True)
class IncompressibilityTerm:
    """Weak incompressibility: the wall volume held to a target (paper eq. 9,
    :func:`meshrecon.fitting.terms.volume_term`), e.g. every frame's to the end-diastolic fit's."""

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
    target_ml: float
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = volume_term(state["V"], self.pre.F, self.target_ml, self.weight)
        return v, {"V": g}


def cavity_bound_terms(ctx):
    """The cavity's bounds ``options.cavity_volume_ml``: two constraints or the penalty
    (:meth:`~meshrecon.fitting.stages.StageContext.bound`)."""
    bounds = ctx.cavity_bounds
    if bounds is None:
        return [], []
    return ctx.bound([CavityBoundConstraint(ctx.pre, float(bounds[0]), -1.0),
                      CavityBoundConstraint(ctx.pre, float(bounds[1]), 1.0)],
                     CavityVolumeTerm(ctx.pre, tuple(bounds), ctx.options.volume_weight))


def incompressibility_terms(ctx):
    """The wall's volume held to ``options.myocardial_volume_ml`` (with free modes)."""
    o = ctx.options
    if ctx.has_modes and o.myocardial_volume_ml is not None and o.incompressibility_weight > 0:
        return [IncompressibilityTerm(ctx.pre, float(o.myocardial_volume_ml), o.incompressibility_weight)], []
    return [], []
