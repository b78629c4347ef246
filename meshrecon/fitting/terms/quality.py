"""Triangle quality: corner angles held inside a good range."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.angles import triangle_angles, triangle_angles_vjp

__all__ = ["QUALITY_RANGE_DEG", "angle_quality_penalty", "AngleQualityTerm"]


#: Corner angles a fit keeps its triangles within (degrees), a little inside the good-angle
#: ratio's [30, 120] so that the penalty acts before a triangle turns bad.
QUALITY_RANGE_DEG = (35.0, 110.0)


def angle_quality_penalty(V, F, range_deg=QUALITY_RANGE_DEG, weight: float = 1.0):
    """Triangle quality: ``weight / m * sum over corners of hinge(lo - theta)^2 + hinge(theta - hi)^2``.

    Zero while every corner angle ``theta`` (radians) of the ``m`` triangles lies in ``range_deg``;
    a smooth (C1) push back inside otherwise. More GHD modes follow real anatomy further but let
    some triangles shear (on a real patient's base the good-angle ratio fell to 0.89 with 100
    modes): this term keeps them good without holding the shape.

    Notes
    -----
    ``d value / d theta = weight / m * (2 hinge(theta - hi) - 2 hinge(lo - theta))``, pulled back
    to the vertices by :func:`meshrecon.geometry.angles.triangle_angles_vjp`.
    """
    lo, hi = np.radians(np.asarray(range_deg, float))
    theta = triangle_angles(V, F)
    a = np.maximum(lo - theta, 0.0)
    b = np.maximum(theta - hi, 0.0)
    m = max(1, np.shape(F)[0])
    value = weight * float(np.sum(a * a) + np.sum(b * b)) / m
    return value, triangle_angles_vjp(V, F, weight * (2.0 * b - 2.0 * a) / m)


@dataclass(frozen=True)
class AngleQualityTerm:
    """``weight *`` :func:`meshrecon.fitting.terms.angle_quality_penalty`: corner angles kept good."""

    F: np.ndarray
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = angle_quality_penalty(state["V"], self.F, weight=self.weight)
        return v, {"V": g}


def quality_terms(ctx):
    """The angle-quality penalty (``options.quality_weight`` > 0, with free modes)."""
    if ctx.has_modes and ctx.options.quality_weight > 0:
        return [AngleQualityTerm(ctx.pre.F, ctx.options.quality_weight)], []
    return [], []
