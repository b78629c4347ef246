"""What a biventricular fit or cycle writes: the surfaces (PLY, world mm), its report and parameters."""

from __future__ import annotations

import json
import os

import numpy as np

from ..biv.surfaces import MYOCARDIUM_DENSITY_G_ML, biv_surfaces, septal_thickness
from ..biv.template import BIV_REGION_NAMES
from ..io.atomic import json_safe, output_folder, write_report
from ..io.meshes import write_mesh
from .cycle import cycle_report, write_cycle_outputs
from .fit import fit_report

__all__ = ["biv_report", "biv_cycle_report", "write_biv_outputs", "write_biv_cycle_outputs", "BIV_FILES"]

#: The files of a biventricular fit folder, besides ``report.json``, ``params.npz`` and ``overlay.png``.
BIV_FILES = {"mesh": "mesh.ply", "lv_myocardium": "lv_myocardium.ply", "lv_endo": "lv_endo.ply",
             "rv_endo": "rv_endo.ply", "epi": "epi.ply"}


def _quality(V, F) -> dict:
    from ..geometry import good_angle_ratio
    from ..geometry.topology import mesh_report

    r = mesh_report(V, F)
    return {"vertices": int(V.shape[0]), "faces": int(F.shape[0]), "watertight": r.watertight, "genus": r.genus,
            "gar": round(good_angle_ratio(V, F), 4)}


def _wall_summary(result) -> dict:
    """The RV free wall's thickness: fitted (median, 10th and 90th percentile on the free wall, the band) or the prior."""
    w = result.rv.wall
    if w is None:
        return {"rv_free_wall": result.rv_wall_mm, "rv_free_wall_fitted": False,
                "rv_free_wall_note": "a prior (no label shows the RV free wall: FitOptions.rv_myo / --rv-myo fits it); the "
                                     "RV's epicardium is its endocardium moved out by it"}
    from ..dvs.losses import hard_dice
    from ..dvs.rasterize import inside_mask
    from ..biv.wall import wall_surface

    t = w.thickness[w.weights > 0.5]
    s = w.samples
    outer = wall_surface(result.rv.V, result.rv.F, w.weights, w.thickness)
    inside = inside_mask(outer, result.rv.F, s.points) & ~inside_mask(result.rv.V, result.rv.F, s.points)
    return {"rv_free_wall": round(float(np.median(t)), 3), "rv_free_wall_fitted": True,
            "rv_free_wall_p10_p90": [round(float(x), 3) for x in np.percentile(t, [10, 90])],
            "rv_free_wall_band": list(w.band), "rv_free_wall_dice": round(hard_dice(inside, s.labels > 0.5), 4),
            "rv_free_wall_label": result.rv_myo_label, "rv_free_wall_stages": w.stages,
            "rv_free_wall_constraints": {k: round(float(v), 6) for k, v in w.constraint_values.items()}}


def biv_report(result, surfaces: dict | None = None) -> dict:
    """The report of a :class:`~meshrecon.biv.fit.BivResult`: the LV-only report under ``"lv"``, then the
    RV and the biventricular measures (volumes ml, masses g at 1.05 g/ml, thicknesses mm)."""
    from ..dvs.losses import hard_dice
    from ..dvs.rasterize import inside_mask
    from ..geometry import enclosed_volume

    surfaces = biv_surfaces(result) if surfaces is None else surfaces
    lv_rep = fit_report(result.lv)
    rv, t = result.rv, result.template
    vol = {k: enclosed_volume(*surfaces[k]) / 1000.0 for k in ("lv_endo", "rv_endo", "epi", "lv_outer")}
    lv_myo = enclosed_volume(result.lv.V, result.lv.F) / 1000.0
    rv_free = vol["epi"] - vol["lv_outer"] - vol["rv_endo"]  # the free wall: what the RV adds to the LV's outside
    sept = septal_thickness(surfaces["lv_endo"], rv.V, t.rv.vertex_regions)
    s = rv.samples
    inside = inside_mask(rv.V, rv.F, s.points)
    ins = rv.V[t.insertions]
    return {
        "template": "biv",
        "volumes": {"lv_cavity_ml": round(vol["lv_endo"], 3), "rv_cavity_ml": round(vol["rv_endo"], 3),
                    "lv_myocardium_ml": round(lv_myo, 3), "rv_free_wall_ml": round(rv_free, 3),
                    "epicardium_ml": round(vol["epi"], 3)},
        "masses_g": {"lv_myocardium": round(MYOCARDIUM_DENSITY_G_ML * lv_myo, 2),
                     "rv_free_wall": round(MYOCARDIUM_DENSITY_G_ML * rv_free, 2), "density_g_ml": MYOCARDIUM_DENSITY_G_ML},
        "thickness_mm": {"septum_median": round(float(np.median(sept)), 2) if sept.size else None,
                         "septum_p10_p90": [round(float(x), 2) for x in np.percentile(sept, [10, 90])] if sept.size else None,
                         **_wall_summary(result)},
        "rv": {"dice": round(hard_dice(inside, s.labels > 0.5), 4), "label": result.rv_label,
               "mesh": _quality(rv.V, rv.F), "stages": rv.stages, "seconds": round(rv.seconds, 3),
               "evaluations": int(sum(st["n_evals"] for st in rv.stages)), "modes_used": int(rv.basis.n_modes),
               "samples": s.summary(),
               "insertion_points_mm": {"anterior": np.round(ins[0], 2).tolist(), "inferior": np.round(ins[1], 2).tolist()}},
        "surfaces": {k: _quality(*surfaces[k]) for k in ("lv_endo", "rv_endo", "epi")},
        "regions": {str(k): v for k, v in BIV_REGION_NAMES.items()},
        "seconds": {"lv": round(result.lv.seconds, 3), "rv": round(rv.seconds, 3), "total": round(result.seconds, 3)},
        "lv": lv_rep,
        "warnings": list(result.warnings),
        "units": "mm, world (scanner) coordinates",
    }


def biv_cycle_report(result) -> dict:
    """The report of a :class:`~meshrecon.biv.cycle.BivCycleResult`: the LV cycle's (:func:`~meshrecon.outputs.cycle.cycle_report`)
    with the RV's columns per frame and its function under ``"rv"``."""
    rep = cycle_report(result.lv)
    fn = result.rv_function()
    for row, r, v, g in zip(rep["frames"], result.rv, fn["rv_ml"], fn["rv_gls_curve_pct"]):
        row["rv_ml"] = round(float(v), 3)
        row["rv_gls_pct"] = round(float(g), 3)
        row["rv_evaluations"] = int(sum(st["n_evals"] for st in r.stages))
        if r.wall is not None:
            row["rv_free_wall_mm"] = round(float(np.median(r.wall.thickness[r.wall.weights > 0.5])), 3)
    ed_lv, es_lv = result.lv.ed, result.lv.es
    rep["rv"] = {
        **{k: round(fn[k], 3) for k in ("rvedv_ml", "rvesv_ml", "rvsv_ml", "rvef_pct", "rv_gls_pct")},
        "rv_ed_frame": int(result.frames[fn["rv_ed"]]), "rv_es_frame": int(result.frames[fn["rv_es"]]),
        "rv_ml_at_lv_ed": round(float(fn["rv_ml"][ed_lv]), 3), "rv_ml_at_lv_es": round(float(fn["rv_ml"][es_lv]), 3),
        "label": result.rv_label, "seconds": round(sum(r.seconds for r in result.rv), 3),
        "evaluations": int(sum(st["n_evals"] for r in result.rv for st in r.stages)),
        "notes": list(result.notes),
    }
    rep.update({k: rep["rv"][k] for k in ("rvedv_ml", "rvesv_ml", "rvsv_ml", "rvef_pct")})
    rep["seconds"] = round(result.seconds, 3)
    return rep


def write_biv_outputs(result, volumes, out_dir, force: bool = False, overlay: bool = True, page="inline",
                      page_title: str | None = None) -> dict:
    """Write a biventricular fit folder: ``mesh.ply`` (both surfaces, per-vertex ``region``),
    ``lv_myocardium.ply``, the closed ``lv_endo.ply``, ``rv_endo.ply`` and ``epi.ply``,
    ``report.json``, ``params.npz``, ``overlay.png`` and ``report.html`` (the QC page of the LV's
    fit with the RV's volume and Dice; ``page`` as :func:`meshrecon.outputs.fit.write_fit_outputs`).
    Nothing is left half-written.

    Returns the report (as written).
    """
    surfaces = biv_surfaces(result)
    report = json_safe(biv_report(result, surfaces))
    with output_folder(out_dir, force) as tmp:
        t = result.template
        V, F, reg = t.mesh(result.lv.V, result.rv.V)
        write_mesh(os.path.join(tmp, BIV_FILES["mesh"]), V, F, {"region": reg})
        write_mesh(os.path.join(tmp, BIV_FILES["lv_myocardium"]), result.lv.V, result.lv.F,
                   {"region": t.lv.vertex_regions})
        for k in ("lv_endo", "rv_endo"):
            write_mesh(os.path.join(tmp, BIV_FILES[k]), *surfaces[k])
        write_mesh(os.path.join(tmp, BIV_FILES["epi"]), *surfaces["epi"], {"region": surfaces["epi_regions"]})
        report["outputs"] = {**BIV_FILES, "report": "report.json", "params": "params.npz"}
        lp, rp = result.lv.params, result.rv.params
        np.savez(os.path.join(tmp, "params.npz"), q=lp.q, s=lp.s, t=lp.t, phi=lp.phi,
                 base_lift=result.lv.base_lift if result.lv.base_lift is not None else np.zeros(0),
                 rv_q=rp.q, rv_s=rp.s, rv_t=rp.t, rv_phi=rp.phi, rv_template_V=t.rv.V, template="biv",
                 template_recipe=json.dumps({"lv": t.lv.recipe, "rv": t.rv.recipe}))
        if overlay:
            from ..viz.overlay import slice_overlay

            slice_overlay(V, F, volumes, os.path.join(tmp, "overlay.png"),
                          title=f"meshrecon fit --template biv: LV Dice {report['lv']['dice']['overall']:.3f}, "
                                f"RV Dice {report['rv']['dice']:.3f} on the labelled points")
            report["outputs"]["overlay"] = "overlay.png"
        if page is not None:
            report["outputs"]["page"] = "report.html"
        write_report(os.path.join(tmp, "report.json"), report)
        if page is not None:
            from ..report import write_fit_page

            lv = dict(report["lv"], rv={"cavity_ml": report["volumes"]["rv_cavity_ml"], "dice": report["rv"]["dice"]})
            write_fit_page(tmp, volumes=volumes, plotly_js=page, report=lv,
                           title=page_title or f"meshrecon fit --template biv: {os.path.basename(os.path.abspath(out_dir))}")
    return report


def write_biv_cycle_outputs(result, out_dir, force: bool = False, animation: bool = True) -> dict:
    """Write a :class:`~meshrecon.biv.cycle.BivCycleResult`: the LV cycle's folder
    (:func:`meshrecon.outputs.cycle.write_cycle_outputs`) with ``frames/rv_XXX.ply`` (the closed RV
    cavity of every frame, one connectivity, per-vertex ``region``), ``rv_cycle.npz`` (RV vertices
    ``(T, n, 3)``, faces, the RV template's vertices and every frame's RV parameters) and the RV's
    columns in ``curves.csv`` and ``report.json``.

    Returns the report (as written).
    """

    t = result.template

    def rv_files(folder, report):
        names = []
        for f, r in zip(result.frames, result.rv):
            names.append(os.path.join("frames", f"rv_{f:03d}.ply"))
            write_mesh(os.path.join(folder, names[-1]), r.V, r.F, {"region": t.rv.vertex_regions})
        P = [r.params for r in result.rv]
        np.savez(os.path.join(folder, "rv_cycle.npz"), vertices=np.stack([r.V for r in result.rv]), faces=t.rv.F,
                 frames=np.asarray(result.frames), rv_template_V=t.rv.V, phi=np.stack([p.phi for p in P]),
                 q=np.stack([p.q for p in P]), s=np.array([p.s for p in P]), t=np.stack([p.t for p in P]))
        report["outputs"].update({"rv_frames": names, "rv_cycle": "rv_cycle.npz"})

    return write_cycle_outputs(result.lv, out_dir, force=force, animation=animation, report=biv_cycle_report(result),
                               extra=rv_files)
