"""The result of a fit: the mesh in world mm and how it was obtained."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dvs.rasterize import inside_mask
from ..dvs.sampling import SampleSet
from ..dvs.losses import hard_dice
from ..ghd.harmonics import HarmonicBasis
from ..ghd.model import GHDParams
from ..lv.template import Template
from .align import AnatomicalFrame
from .options import FitOptions

__all__ = ["FitResult"]


@dataclass
class FitResult:
    """A fitted mesh in world mm and how it was obtained.

    Attributes
    ----------
    V : (n, 3) float ndarray
        Vertices in world mm.
    F : (m, 3) int ndarray
        The template's faces.
    params : GHDParams or None
        Pose and mode coefficients (the vertex-wise model has its pose only).
    shifts : dict or None
        Per-slice shift estimates (see :func:`meshrecon.fitting.shifts.shift_report`).
    base_lift : (3,) ndarray or None
        The basal rim's lift ``(h, p, q)`` in template mm (:class:`meshrecon.fitting.blocks.BaseBlock`),
        None without a base block; ``V`` includes it.
    base_plane : BasePlane or None
        The base plane estimated from the labels (the rim's start).
    capacity : Capacity or None
        The modes and points the fit used and why (:mod:`meshrecon.fitting.capacity`).
    stages : list of dict
        What every stage of the continuation did.
    """

    V: np.ndarray
    F: np.ndarray
    template: Template
    basis: HarmonicBasis | None
    params: GHDParams | None
    frame: AnatomicalFrame
    samples: SampleSet
    stages: list
    options: FitOptions
    seconds: float
    inputs: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    shifts: dict | None = None
    base_lift: np.ndarray | None = None
    base_plane: object = None
    capacity: object = None

    def dice_on_samples(self, points=None) -> dict:
        """Hard Dice of the mesh on the labelled points, per input and overall.

        ``points`` replaces the sample positions (e.g. the shift-corrected ones).
        """
        s = self.samples
        inside = inside_mask(self.V, self.F, s.points if points is None else points)
        y = s.labels > 0.5
        per = {name: hard_dice(inside[s.source_ids == i], y[s.source_ids == i]) for i, name in enumerate(s.sources)}
        return {"overall": hard_dice(inside, y), "per_input": per}

    def slice_shifts(self) -> dict:
        """``{(input index, slice index): world shift (3,)}`` of the shifted slices (empty if none):
        where each slice's content really was is its header's position plus its shift."""
        if self.shifts is None:
            return {}
        return {(i, k): np.asarray(row["shift_world_mm"], float)
                for (i, _, k), row in zip(self.samples.slices, self.shifts["slices"]) if row["shifted"]}
