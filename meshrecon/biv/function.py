"""Right-ventricular function from fitted RV cavities: volumes, ejection fraction, free-wall strain.

* RV cavity volume: the closed RV endocardium's enclosed volume (the valve planes closed, as
  biv-me's valve caps close them).
* RVEDV and RVESV: the largest and the smallest RV volume (over a cycle; of the ED and ES fit
  for two frames), RVSV their difference, RVEF ``100 SV / EDV``.
* RV free-wall GLS: the length of the free wall's mid line (the RV template's free wall cut by
  the plane ``y = 0`` through its centre, from the apex to the base; each point a fixed blend of
  the two vertices of a template edge, so it follows the material) relative to ED, in percent;
  shortening is negative (the echocardiographic RV free-wall strain).
"""

from __future__ import annotations

import numpy as np

from ..geometry import enclosed_volume
from .template import REGION_RV_FREE, Template

__all__ = ["FreeWallLine", "free_wall_line", "rv_volumes_ml", "rv_function", "rv_clinical"]


class FreeWallLine:
    """Points on template edges ``(a, b)`` at fixed blends ``w``: ``(1 - w) V[a] + w V[b]``, in order."""

    def __init__(self, edges: np.ndarray, weights: np.ndarray):
        self.edges, self.weights = np.asarray(edges, np.int64), np.asarray(weights, float)

    def points(self, V) -> np.ndarray:
        V = np.asarray(V, float)
        w = self.weights[:, None]
        return (1.0 - w) * V[self.edges[:, 0]] + w * V[self.edges[:, 1]]

    def length(self, V) -> float:
        return float(np.linalg.norm(np.diff(self.points(V), axis=0), axis=1).sum())


def free_wall_line(rv: Template) -> FreeWallLine:
    """The RV free wall's mid line of a template in its own coordinates (the module notes)."""
    import igl

    V, F = rv.V, rv.F
    E = np.asarray(igl.edges(np.ascontiguousarray(F, np.int64)), np.int64)
    free = rv.vertex_regions == REGION_RV_FREE
    y = V[:, 1]
    cross = free[E[:, 0]] & free[E[:, 1]] & (np.sign(y[E[:, 0]]) != np.sign(y[E[:, 1]]))
    E = E[cross]
    w = y[E[:, 0]] / (y[E[:, 0]] - y[E[:, 1]])
    P = (1.0 - w)[:, None] * V[E[:, 0]] + w[:, None] * V[E[:, 1]]
    c = P.mean(axis=0)
    # the cut is an arc in the x-z plane round the cavity: order its points by angle about their centre
    order = np.argsort(np.arctan2(P[:, 2] - c[2], P[:, 0] - c[0]))
    P, E, w = P[order], E[order], w[order]
    # keep the outer wall only: the arc's points farther from the LV axis than the centre
    keep = P[:, 0] >= c[0]
    if keep.sum() < 3:
        raise RuntimeError(f"template {rv.name!r}: its free wall has no mid line in the plane y = 0")
    return FreeWallLine(E[keep], w[keep])


def rv_volumes_ml(meshes) -> np.ndarray:
    """RV cavity volume (ml) of every ``(V, F)``."""
    return np.array([enclosed_volume(V, F) / 1000.0 for V, F in meshes])


def rv_function(meshes, rv: Template, ed: int | None = None, es: int | None = None) -> dict:
    """RVEDV, RVESV, RVSV (ml), RVEF (%), the ED and ES frames' positions and free-wall GLS (%).

    ``ed``, ``es``: positions in ``meshes`` of the RV's end-diastole and end-systole (default
    the largest and the smallest RV volume). GLS is each frame's free-wall line length relative
    to ED; ``rv_gls_pct`` its value of largest magnitude (the peak shortening).
    """
    vol = rv_volumes_ml(meshes)
    ed = int(np.argmax(vol)) if ed is None else int(ed)
    es = int(np.argmin(vol)) if es is None else int(es)
    if vol[ed] <= 0:
        raise ValueError(f"the RV cavity's volume is {vol[ed]:.3g} ml at end-diastole; is the mesh inside out?")
    line = free_wall_line(rv)
    L = np.array([line.length(V) for V, _ in meshes])
    gls = 100.0 * (L / L[ed] - 1.0)
    return {"rvedv_ml": float(vol[ed]), "rvesv_ml": float(vol[es]), "rvsv_ml": float(vol[ed] - vol[es]),
            "rvef_pct": float(100.0 * (vol[ed] - vol[es]) / vol[ed]), "rv_ed": ed, "rv_es": es,
            "rv_gls_pct": float(gls[int(np.argmax(np.abs(gls)))]), "rv_gls_curve_pct": gls, "rv_ml": vol}


def rv_clinical(ed, es) -> dict:
    """``rvedv_ml, rvesv_ml, rvsv_ml, rvef_pct`` and ``rv_gls_pct`` (free wall) from the ED and ES
    biventricular fit folders (:class:`~meshrecon.outputs.folder.FitFolder`)."""
    (Ve, Fe, _), (Vs, Fs, _) = ed.part("rv"), es.part("rv")
    if Fe.shape != Fs.shape or not np.array_equal(Fe, Fs):
        raise ValueError(f"{ed.path} and {es.path}: the two RV cavities do not share the template connectivity")
    tpl = ed.rv_template()
    if tpl is None:
        raise ValueError(f"{ed.path}: params.npz holds no rv_template_V; the free-wall strain needs the RV template")
    out = rv_function([(Ve, Fe), (Vs, Fs)], tpl, ed=0, es=1)
    if out["rvesv_ml"] > out["rvedv_ml"]:
        raise ValueError(f"end-diastole RV cavity {out['rvedv_ml']:.1f} ml is smaller than end-systole "
                         f"{out['rvesv_ml']:.1f} ml; are --ed and --es swapped?")
    return {k: out[k] for k in ("rvedv_ml", "rvesv_ml", "rvsv_ml", "rvef_pct", "rv_gls_pct")}
