"""Priors on the blocks' own parameters (modes, slice shifts, the basal rim) and on the rim's height."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_finite_array, as_positive_float

__all__ = ["ModePriorTerm", "ShiftPriorTerm", "BasePriorTerm", "RimHeightTerm", "plane_height_penalty"]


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


def plane_height_penalty(V, idx, centre, normal, sigma_mm: float, weight: float = 1.0):
    """Gaussian prior on the mean height of the vertices ``idx`` above a plane.

    ``h = mean_i (V_i - centre) . n`` (mm, ``n`` the plane's unit normal) and
    ``value = weight * h^2 / sigma^2``; ``dV_i = 2 weight h / sigma^2 * n / |idx|`` on ``idx``, 0 elsewhere.
    """
    V = as_finite_array(V, "V", shape=(None, 3))
    idx = np.asarray(idx, np.int64)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    sigma = as_positive_float(sigma_mm, "sigma_mm")
    h = float(np.mean((V[idx] - np.asarray(centre, float)) @ n))
    k = weight / sigma**2
    g = np.zeros_like(V)
    np.add.at(g, idx, (2.0 * k * h / idx.size) * n)
    return k * h * h, g


def mode_prior_terms(ctx):
    """The Tikhonov prior on the modes (``options.shape_prior`` > 0, with free modes)."""
    return ([ModePriorTerm(ctx.options.shape_prior)], []) if ctx.has_modes and ctx.options.shape_prior else ([], [])


def shift_prior_terms(ctx):
    """The slice shifts' prior, where the stage shifts slices (:meth:`meshrecon.fitting.shifts.StageShifts.terms`)."""
    return (ctx.shifts.terms(), []) if ctx.shifts is not None else ([], [])


def base_prior_terms(ctx):
    """The basal rim's prior, where the rim's lift is free."""
    if ctx.base is not None and ctx.base.free and ctx.base_prior is not None:
        return [ctx.base_prior], []
    return [], []


def rim_height_terms(ctx):
    """The unseen base's rim height, on a GHD stage; a cavity band given says more about an unseen base's
    extent than the generic prior does, and replaces it."""
    if ctx.rim_prior is not None and ctx.is_ghd and ctx.cavity_bounds is None:
        return [ctx.rim_prior], []
    return [], []
