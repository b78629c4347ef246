"""Validation of a fit's label inputs, once, before any work."""

from __future__ import annotations

import numpy as np

from ..dvs.sampling import check_overlap, slice_axis
from ..io.volumes import LabelVolume, label_values_text
from .options import FitOptions
from .plausibility import (
    check_heart_extent,
    check_label_geometry,
    check_spacing,
    check_spatial_information,
)

__all__ = ["check_inputs"]


def check_inputs(volumes, options: FitOptions) -> list:
    """The label volumes of a fit, validated once: labels present, enough planes, nothing cut off,
    plausible geometry (:mod:`meshrecon.fitting.plausibility`). Returns them as a list."""
    if isinstance(volumes, LabelVolume):
        volumes = [volumes]
    volumes = list(volumes)
    if not volumes:
        raise ValueError("inputs: expected at least one label volume")
    check_spatial_information(volumes)
    check_overlap(volumes)
    if options.check:
        for v in volumes:
            check_spacing(v, options.spacing_range_mm)
    present = [set(v.values.tolist()) for v in volumes]
    for name, val in (("myo", options.myo), ("cavity", options.cavity), ("rv", options.rv), ("rv-myo", options.rv_myo)):
        if val is not None and not any(val in p for p in present):
            found = "; ".join(f"{v.name}: {label_values_text(sorted(p))}" for v, p in zip(volumes, present))
            raise ValueError(f"--{name}: label value {val} not present in any input; values found: {found}")
    planes = 0
    for v in volumes:
        ax = slice_axis(v)
        ijk = v.indices_of(options.myo)
        planes += int(np.unique(ijk[:, ax]).size)
        if not options.allow_border and ijk.size:
            for a in (a for a in range(3) if a != ax):
                if ijk[:, a].min() == 0 or ijk[:, a].max() == v.shape[a] - 1:
                    raise ValueError(
                        f"{v.name}: the myocardium touches the field-of-view border (image axis {a}); the anatomy "
                        "is cut off there. Crop less, or pass allow_border=True (CLI --allow-border) to fit anyway"
                    )
    if planes < 2:
        raise ValueError(f"inputs: the myocardium appears in {planes} image plane(s); a 3-D fit needs at least two")
    if options.check:
        check_heart_extent(volumes, options.myo)
        check_label_geometry(volumes, options.myo, options.cavity, options.rv)
    return volumes
