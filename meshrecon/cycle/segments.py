"""AHA 17-segment regional analysis on the template, and the bull's-eye plot.

Segments are defined once on the canonical template (its frame: long axis +z from apex to
base, base plane z = 0, septum +x towards the RV, so +y is anterior), which every frame's
fit shares, so a segment is the same template region in every frame:

* along the long axis, from the base (z = 0) to the endocardial apex: the basal, mid and
  apical thirds of the first 90 %, and the apical cap (segment 17) below;
* around it, the angle from the septum towards the anterior wall: six 60-degree sectors in
  the basal (1-6) and mid (7-12) rings, centred on anterior (90), anteroseptal (30),
  inferoseptal (-30), inferior (-90), inferolateral (-150), anterolateral (150); four
  90-degree sectors in the apical ring (13 anterior, 14 septal, 15 inferior, 16 lateral).

Per segment and frame: the wall thickness at its endocardial vertices (soft-min distance to
the epicardium, :func:`meshrecon.fitting.terms.wall_thickness`), radial strain as thickening
from ED, and the longitudinal and circumferential engineering strain of its endocardial
faces from ED (per-face deformation gradient along the template's directions,
:func:`meshrecon.lv.clinical.face_strains`), area-weighted.
"""

from __future__ import annotations

import numpy as np

from ..fitting.terms import thickness_precompute, wall_thickness
from ..geometry import face_areas
from ..lv.clinical import face_strains
from ..lv.template import REGION_BASE, REGION_ENDO

__all__ = ["AHA_NAMES", "aha_of_points", "aha_segments", "segmental_analysis", "bullseye_plot"]

AHA_NAMES = {
    1: "basal anterior", 2: "basal anteroseptal", 3: "basal inferoseptal", 4: "basal inferior",
    5: "basal inferolateral", 6: "basal anterolateral", 7: "mid anterior", 8: "mid anteroseptal",
    9: "mid inferoseptal", 10: "mid inferior", 11: "mid inferolateral", 12: "mid anterolateral",
    13: "apical anterior", 14: "apical septal", 15: "apical inferior", 16: "apical lateral", 17: "apex",
}
#: Sector centres (degrees from the septum towards anterior) of the basal/mid rings and the apical ring.
_RING6 = (90.0, 30.0, -30.0, -90.0, -150.0, 150.0)
_RING4 = (90.0, 0.0, -90.0, 180.0)


def aha_of_points(P, depth_apex: float) -> np.ndarray:
    """AHA segment (1-17) of canonical points ``P``: the ring by depth below the base plane (``z = 0``)
    over ``depth_apex`` (the endocardial apex's depth), the sector by the angle from the septum (+x)."""
    P = np.asarray(P, float)
    depth = -P[:, 2] / depth_apex  # 0 at the base, 1 at the endocardial apex
    theta = np.degrees(np.arctan2(P[:, 1], P[:, 0]))

    def sector(centres):
        d = (theta[:, None] - np.asarray(centres)[None, :] + 180.0) % 360.0 - 180.0
        return np.argmin(np.abs(d), axis=1)

    ring = np.where(depth < 0.3, 0, np.where(depth < 0.6, 1, np.where(depth < 0.9, 2, 3)))
    s6, s4 = sector(_RING6), sector(_RING4)
    return np.where(ring == 0, 1 + s6, np.where(ring == 1, 7 + s6, np.where(ring == 2, 13 + s4, 17))).astype(np.int64)


def aha_segments(template_V, vertex_regions) -> np.ndarray:
    """AHA segment (1-17) of every vertex of the canonical template; 0 for basal-rim vertices."""
    V = np.asarray(template_V, float)
    reg = np.asarray(vertex_regions)
    seg = aha_of_points(V, -V[reg == REGION_ENDO, 2].min())
    return np.where(reg != REGION_BASE, seg, 0).astype(np.int64)


def segmental_analysis(vertices, template, ed: int) -> dict:
    """Per-segment thickness, thickening and strains over a fitted sequence.

    Parameters
    ----------
    vertices : (T, n, 3) float ndarray
        Every frame's fitted vertices (one template).
    template : Template
        The canonical template (regions and local frames).
    ed : int
        Index of end-diastole in ``vertices``.

    Returns
    -------
    dict
        ``segments``: one dict per AHA segment (``segment``, ``name``, and per frame
        ``thickness_mm``, ``radial_pct``, ``circumferential_pct``, ``longitudinal_pct``, all
        ``(T,)`` arrays), and the per-vertex ``labels``.
    """
    Vs = np.asarray(vertices, float)
    seg = aha_segments(template.V, template.vertex_regions)
    pre = thickness_precompute(template)
    q_seg = seg[pre.query]
    endo_F = template.F[template.face_regions == REGION_ENDO]
    c = seg[endo_F]  # a face's segment: that of most of its corners (the lowest when all three differ)
    f_seg = np.where(c[:, 1] == c[:, 2], c[:, 1],
                     np.where((c[:, 0] == c[:, 1]) | (c[:, 0] == c[:, 2]), c[:, 0], c.min(axis=1)))
    th = np.stack([wall_thickness(V, pre)[0] for V in Vs])  # (T, k)
    area = face_areas(Vs[ed], endo_F)
    strain = {}
    for which, key in ((0, "longitudinal"), (1, "circumferential")):
        rows = []
        for V in Vs:
            e, ok = face_strains(Vs[ed], V, endo_F, template.frames, template.V, which)
            rows.append((e, ok))
        strain[key] = rows
    out = []
    for s in range(1, 18):
        mq = q_seg == s
        mf = f_seg == s
        t = th[:, mq].mean(axis=1) if mq.any() else np.full(Vs.shape[0], np.nan)
        row = {"segment": s, "name": AHA_NAMES[s], "thickness_mm": t, "radial_pct": 100.0 * (t / t[ed] - 1.0)}
        for key, rows in strain.items():
            vals = []
            for e, ok in rows:
                m = mf & ok
                vals.append(100.0 * float(np.sum(e[m] * area[m]) / np.sum(area[m])) if m.any() else np.nan)
            row[f"{key}_pct"] = np.array(vals)
        out.append(row)
    return {"segments": out, "labels": seg}


def bullseye_plot(values, path, title: str = "", label: str = "", cmap: str = "RdBu_r", clim=None, dpi: int = 90) -> str:
    """The standard AHA bull's-eye of 17 values (segment 1 first): anterior at the top,
    septum on the left, the basal ring outermost, the apex in the centre."""
    from ..viz.plots import pyplot, save_png

    plt = pyplot()
    import matplotlib

    v = np.asarray(values, float)
    if v.shape != (17,):
        raise ValueError(f"values: expected 17 segment values (segment 1 first), got shape {v.shape}")
    lo, hi = clim if clim is not None else (np.nanmin(v), np.nanmax(v))
    if not hi > lo:
        hi = lo + 1.0
    norm = matplotlib.colors.Normalize(lo, hi)
    cm = matplotlib.colormaps[cmap]
    fig = plt.figure(figsize=(4.2, 4.0))
    ax = fig.add_subplot(111, projection="polar")
    rings = ((3.0, 4.0, 1, _RING6, 60.0), (2.0, 3.0, 7, _RING6, 60.0), (1.0, 2.0, 13, _RING4, 90.0))
    for r0, r1, first, centres, width in rings:
        for k, c in enumerate(centres):
            phi = np.radians(180.0 - c)  # septum (0) on the left, anterior (90) at the top
            val = v[first - 1 + k]
            ax.bar(phi, r1 - r0, width=np.radians(width), bottom=r0, color=cm(norm(val)) if np.isfinite(val) else "0.8",
                   edgecolor="k", linewidth=0.8)
            ax.text(phi, 0.5 * (r0 + r1), f"{first + k}\n{val:.1f}", ha="center", va="center", fontsize=6.5,
                    color=_ink(cm(norm(val))) if np.isfinite(val) else "k")
    ax.bar(0, 1.0, width=2 * np.pi, bottom=0, color=cm(norm(v[16])) if np.isfinite(v[16]) else "0.8",
           edgecolor="k", linewidth=0.8)
    ax.text(0, 0, f"17\n{v[16]:.1f}", ha="center", va="center", fontsize=6.5,
            color=_ink(cm(norm(v[16]))) if np.isfinite(v[16]) else "k")
    ax.set_axis_off()
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cm), ax=ax, shrink=0.7, label=label)
    if title:
        ax.set_title(title, fontsize=9)
    return save_png(fig, path, dpi)


def _ink(rgba) -> str:
    """Black or white text, whichever reads on a segment's colour."""
    r, g, b = rgba[:3]
    return "k" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "w"
