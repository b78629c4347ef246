"""Global strains of a fitted sequence: lengths of plane sections of the walls, frame by frame.

Global longitudinal strain (GLS) and global circumferential strain (GCS) as the
relative change of a wall length from end-diastole, the way contour-based CMR analysis
defines them:

* longitudinal length: the mean length of the four apex-to-base meridians of a surface,
  in the two planes through the long axis along and across the septal direction (each
  plane cuts the surface along two meridians, so half its section length);
* circumferential length: the perimeter of the surface in the plane perpendicular to the
  long axis half-way between the base and the endocardial apex (mid-ventricle).

Both are measured on the endocardium and at mid-wall (the mean of the endocardial and
epicardial lengths). The axes of every frame come from its own fitted pose (the
template's long axis, +z, and septal direction, +x), so the planes follow the heart as
the base descends. :func:`meshrecon.lv.phantoms.cycle_strains` takes the same measures on
the analytic phantom.
"""

from __future__ import annotations

import numpy as np

from ..ghd.rotation import rotation_matrix
from ..lv.template import REGION_BASE, REGION_ENDO, REGION_EPI

__all__ = ["section_length", "wall_lengths", "global_strains"]


def section_length(V, F, origin, normal) -> float:
    """Total length (mm) of the intersection of the triangles ``F`` with a plane.

    Vertices exactly on the plane count as above it (a measure-zero choice that keeps
    every crossing triangle's section one segment).
    """
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    d = (np.asarray(V, float) - np.asarray(origin, float)) @ n
    d = np.where(d == 0.0, 1e-12, d)
    D = d[F]
    total = 0.0
    pts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        da, db = D[:, a], D[:, b]
        cross = (da < 0) != (db < 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(cross, da / (da - db), 0.0)
        Pa, Pb = V[F[:, a]], V[F[:, b]]
        pts.append((cross, Pa + w[:, None] * (Pb - Pa)))
    flags = np.stack([c for c, _ in pts], axis=1)
    P = np.stack([p for _, p in pts], axis=1)
    two = flags.sum(axis=1) == 2
    if two.any():
        seg = P[two][flags[two]].reshape(-1, 2, 3)
        total = float(np.linalg.norm(seg[:, 0] - seg[:, 1], axis=1).sum())
    return total


def wall_lengths(V, template, q) -> dict:
    """Longitudinal and circumferential lengths (mm) of the endocardium and epicardium of
    one fitted mesh, in the frame of its pose quaternion ``q`` (see the module notes)."""
    R = rotation_matrix(q)
    axis, septal, lateral = R[:, 2], R[:, 0], R[:, 1]
    fr, vr = template.face_regions, template.vertex_regions
    endo_f, epi_f = template.F[fr == REGION_ENDO], template.F[fr == REGION_EPI]
    wall = vr != REGION_BASE
    centre = V[wall].mean(axis=0)
    rim = vr == REGION_BASE
    if not rim.any():  # coarse templates: the base faces join the two rims, no vertex of their own
        rim = np.zeros(len(V), bool)
        rim[np.unique(template.F[fr == REGION_BASE])] = True
    base = float((V[rim] @ axis).mean())
    apex = float((V[vr == REGION_ENDO] @ axis).min())
    mid = centre + axis * (0.5 * (base + apex) - centre @ axis)
    out = {}
    for name, faces in (("endo", endo_f), ("epi", epi_f)):
        meridians = 0.25 * (section_length(V, faces, centre, lateral) + section_length(V, faces, centre, septal))
        out[f"longitudinal_{name}_mm"] = meridians
        out[f"circumferential_{name}_mm"] = section_length(V, faces, mid, axis)
    return out


def global_strains(lengths: list, reference: int) -> dict:
    """GLS and GCS (%) of every frame from its :func:`wall_lengths`, relative to ``reference``.

    Returns
    -------
    dict of (T,) ndarrays: ``gls_endo``, ``gcs_endo``, ``gls_mid``, ``gcs_mid``.
    """
    def series(key):
        return np.array([x[key] for x in lengths], float)

    le, lp = series("longitudinal_endo_mm"), series("longitudinal_epi_mm")
    ce, cp = series("circumferential_endo_mm"), series("circumferential_epi_mm")
    out = {}
    for name, x in (("gls_endo", le), ("gcs_endo", ce), ("gls_mid", 0.5 * (le + lp)), ("gcs_mid", 0.5 * (ce + cp))):
        out[name] = 100.0 * (x / x[reference] - 1.0)
    return out
