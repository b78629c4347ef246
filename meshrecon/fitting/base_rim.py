"""The template's basal rim: its vertices, radius and axes, the field that tilts and lifts it (the
rim block's, :class:`meshrecon.fitting.blocks.BaseBlock`) and its start on a base plane.
"""

from __future__ import annotations

import numpy as np

from ..lv.template import REGION_BASE, AnatomicalFrame, Template

__all__ = ["TAPER", "frame_axes", "template_axes", "rim_vertices", "rim_radius", "base_field", "initial_lift", "plane_normal",
           "rim_normal"]


#: Fraction of the template's base-to-apex length over which the rim's lift falls to zero (1: linearly
#: from the base to the apex).
TAPER = 1.0


def frame_axes(frame: AnatomicalFrame):
    """Unit septal, anterior and long axes of a frame (of labels or of a template)."""
    ez = frame.long_axis / np.linalg.norm(frame.long_axis)
    ex = frame.septal - ez * (frame.septal @ ez)
    ex /= np.linalg.norm(ex)
    return ex, np.cross(ez, ex), ez


def template_axes(template: Template):
    """The template's base centre and its unit septal, anterior and long axes."""
    return (template.anatomy.base_centre, *frame_axes(template.anatomy))


def rim_vertices(template: Template) -> np.ndarray:
    """Indices of the basal rim's vertices (those of its faces, the two base circles included)."""
    if template.face_regions is None:
        raise ValueError(f"template {template.name!r}: has no face regions; it has no basal rim")
    return np.unique(template.F[template.face_regions == REGION_BASE])


def rim_radius(template: Template) -> float:
    """Mean distance (template mm) of the basal rim's vertices from the long axis (without regions: the
    largest distance of any vertex)."""
    c, ex, ey, _ = template_axes(template)
    X = template.V - c
    if template.face_regions is None:
        return float(np.max(np.hypot(X @ ex, X @ ey)))
    X = X[rim_vertices(template)]
    return float(np.mean(np.hypot(X @ ex, X @ ey)))


def base_field(template: Template, taper: float = TAPER) -> np.ndarray:
    """``(3, n, 3)``: the displacement of every vertex per mm of the block's three unknowns.

    Raises
    ------
    ValueError
        If the template has no anatomical frame, or ``taper`` is not in (0, 1].
    """
    if template.anatomy is None:
        raise ValueError(f"template {template.name!r}: has no anatomical frame; its base cannot be tilted")
    if not 0.0 < taper <= 1.0:
        raise ValueError(f"taper: expected a fraction of the template's length in (0, 1], got {taper!r}")
    c, ex, ey, ez = template_axes(template)
    X = template.V - c
    z = X @ ez
    R = rim_radius(template)
    depth = taper * max(float(-z.min()), 1e-9)
    w = np.clip((z + depth) / depth, 0.0, 1.0)  # 0 below the taper, 1 at the base (linear: no kink at taper 1)
    f = np.stack([np.ones_like(z), (X @ ex) / R, (X @ ey) / R])
    return (w * f)[:, :, None] * ez[None, None, :]


def initial_lift(template: Template, plane) -> np.ndarray:
    """The block's start (mm): the rim tilted to the slopes of ``plane`` (a
    :class:`~meshrecon.fitting.base_plane.BasePlane`, or None: no tilt); the height comes from the pose."""
    if plane is None:
        return np.zeros(3)
    R = rim_radius(template)
    return np.array([0.0, plane.slopes[0] * R, plane.slopes[1] * R])


def plane_normal(P) -> np.ndarray:
    """Unit normal (sign arbitrary) of the least-squares plane through the points ``P`` ``(n, 3)``."""
    P = np.asarray(P, float)
    return np.linalg.svd(P - P.mean(axis=0))[2][-1]


def rim_normal(V, template: Template) -> np.ndarray:
    """Unit normal (sign arbitrary) of the least-squares plane through the basal rim's vertices of ``V``."""
    return plane_normal(np.asarray(V, float)[rim_vertices(template)])
