"""The report's ``base`` entry: the basal rim a fit ended with, and the labels' base plane it started from."""

from __future__ import annotations

import numpy as np

from ..fitting.base_rim import rim_normal, template_axes

__all__ = ["base_summary"]


def base_summary(result) -> dict | None:
    """The report's ``base`` entry of a fit (None without a base block): the rim's fitted lift and
    tilt to the fitted long axis, and the labels' base plane it started from."""
    if result.base_lift is None or result.template.face_regions is None:
        return None
    from ..ghd.rotation import rotation_matrix

    axis = rotation_matrix(result.params.q) @ template_axes(result.template)[3]
    n = rim_normal(result.V, result.template)
    tilt = float(np.degrees(np.arccos(min(1.0, abs(float(n @ axis))))))
    out = {"lift_mm": np.round(result.base_lift, 3).tolist(), "rim_tilt_deg": round(tilt, 2), "estimate": None}
    p = result.base_plane
    if p is not None:
        out["estimate"] = {"tilt_deg": round(p.tilt_deg(result.frame.long_axis), 2),
                           "tilt_range_deg": list(p.tilt_range_deg) if p.tilt_range_deg is not None else None,
                           "samples": p.n_samples, "unseen": bool(p.unseen),
                           "pixel_samples": p.pixel_samples, "residual_mm": round(p.residual_mm, 2),
                           "centre_mm": np.round(p.centre, 3).tolist(), "normal": np.round(p.normal, 5).tolist()}
    return out
