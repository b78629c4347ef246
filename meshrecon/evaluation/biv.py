"""The biventricular benchmark: fits of both ventricles scored against biv-me's surfaces and the phantom.

For every single-frame case of a real-anatomy folder whose subject has biv-me's surfaces
(``SUBJECT/surfaces/rv_endo_FNN.ply``, :mod:`meshrecon.evaluation.real`'s ``cases.json``) it
fits the LV-only fit and the RV around it (``fit_biv(..., lv=)``: the biventricular fit, whose LV is
the LV-only fit's exactly, without fitting the LV twice), timed, and scores:

* the RV cavity's 3-D Dice against the truth label (the case's ``rv`` value), its volume against
  the truth (``truth.json``'s ``rv_ml`` of the frame) and its mean distance (the symmetric mean of
  the two surfaces' point-to-surface distances) and HD95 to biv-me's RV endocardium;
* the LV myocardium's 3-D Dice;
* GAR and watertightness of every surface; the time of the LV-only fit, of the whole biventricular fit
  (the LV-only fit's time and the RV's) and their ratio.

:func:`biv_phantom_row` does the same on the biventricular phantom (10 mm short-axis stack, 4ch
and 2ch planes) against its analytic RV volume; :func:`biv_cycle_row` fits a cine with both
ventricles and compares RVEDV, RVESV, RVEF and LVEF with ``truth.json``.
"""

from __future__ import annotations

import glob
import json
import os
import time
from dataclasses import replace

import numpy as np

from ..geometry import enclosed_volume, good_angle_ratio
from ..geometry.topology import mesh_report
from .metrics import mesh_dice, surface_distances

__all__ = ["run_biv_benchmark", "biv_case_row", "biv_phantom_row", "biv_cycle_row"]


def _timed(fn, repeat: int):
    """``fn()``'s last result and its best wall time over ``repeat`` runs."""
    best, out = np.inf, None
    for _ in range(max(1, int(repeat))):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return out, best


def _frame_truth(root: str, subject: str) -> dict:
    path = os.path.join(root, subject, "truth.json")
    if not os.path.isfile(path):
        return {}
    with open(path) as fh:
        return {int(f["frame"]): f for f in json.load(fh).get("frames", [])}


def _quality(surfaces) -> dict:
    return {"watertight": all(mesh_report(V, F).watertight for V, F in surfaces),
            "gar_min": round(min(good_angle_ratio(V, F) for V, F in surfaces), 4)}


def biv_case_row(case: dict, root: str, repeat: int = 1) -> dict:
    """One case's row (module notes)."""
    from ..biv import fit_biv
    from ..biv.surfaces import biv_surfaces
    from ..fitting import fit_labels
    from ..io.meshes import read_mesh
    from ..io.volumes import read_labels
    from .real import _options

    vols = [read_labels(p) for p in case["inputs"]]
    options = _options(case)
    lv, t_lv = _timed(lambda: fit_labels(vols, options), repeat)
    biv, t_rv = _timed(lambda: fit_biv(vols, replace(options, template="biv"), lv=lv), repeat)  # the RV around it
    t_biv = t_lv + t_rv
    truth = read_labels(case["truth"])
    labels = case["labels"]
    frame = case.get("frame")
    row = {"name": f"biv/{case['name']}", "frames": frame, "lv_only_seconds": round(t_lv, 2),
           "biv_seconds": round(t_biv, 2), "time_ratio": round(t_biv / t_lv, 3),
           "lv_dice_3d": round(mesh_dice(biv.lv.V, biv.lv.F, truth, labels["myo"]), 4),
           "rv_dice_3d": round(mesh_dice(biv.rv.V, biv.rv.F, truth, labels["rv"]), 4)}
    rv_ml = enclosed_volume(biv.rv.V, biv.rv.F) / 1000.0
    row["rv_ml"] = round(rv_ml, 2)
    ft = _frame_truth(root, case["subject"]).get(frame, {})
    if "rv_ml" in ft:
        row["truth_rv_ml"] = ft["rv_ml"]
        row["rv_error_pct"] = round(100.0 * (rv_ml / ft["rv_ml"] - 1.0), 2)
    surf = os.path.join(root, case["subject"], "surfaces", f"rv_endo_F{frame:02d}.ply") if frame is not None else ""
    if os.path.isfile(surf):
        m = read_mesh(surf)
        d = surface_distances(biv.rv.V, biv.rv.F, m.V, m.F, n_points=10000)
        row["rv_mean_distance_mm"] = round(d["chamfer_mm"], 3)
        row["rv_hd95_mm"] = round(d["hd95_mm"], 2)
    s = biv_surfaces(biv)
    row.update(_quality([(biv.lv.V, biv.lv.F), (biv.rv.V, biv.rv.F), s["lv_endo"], s["epi"]]))
    row.update(gar_lv=round(good_angle_ratio(biv.lv.V, biv.lv.F), 4), gar_rv=round(good_angle_ratio(biv.rv.V, biv.rv.F), 4),
               rv_faces=int(biv.rv.F.shape[0]), lv_faces=int(biv.lv.F.shape[0]),
               rv_evaluations=int(sum(st["n_evals"] for st in biv.rv.stages)))
    return row


def biv_phantom_row(repeat: int = 1) -> dict:
    """The biventricular phantom's row: RV volume against the analytic one, LV against the LV-only fit."""
    from ..biv import fit_biv
    from ..biv.phantom import biv_phantom
    from ..fitting import FitOptions, fit_labels
    from ..lv.phantoms import lax_slice, sax_stack

    ph = biv_phantom()
    fov = 170.0
    vols = [sax_stack(ph, n_slices=10, slice_spacing=10.0, fov=fov), lax_slice(ph, "4ch", fov=fov),
            lax_slice(ph, "2ch", fov=fov)]
    options = FitOptions(myo=2, cavity=1, rv=3, progress=False)
    lv, t_lv = _timed(lambda: fit_labels(vols, options), repeat)
    biv, t_biv = _timed(lambda: fit_biv(vols, replace(options, template="biv")), repeat)
    truth = ph.rv_volume_ml()
    rv_ml = enclosed_volume(biv.rv.V, biv.rv.F) / 1000.0
    from ..fitting.terms import cavity_volume

    return {"name": "biv/phantom", "sizes": "10 mm SAX (10 slices) + 4ch + 2ch", "rv_ml": round(rv_ml, 2),
            "truth_rv_ml": round(truth, 2), "rv_error_pct": round(100.0 * (rv_ml / truth - 1.0), 2),
            "lv_cavity_ml": round(cavity_volume(biv.lv.V, biv.lv.template)[0] / 1000.0, 2),
            "truth_lv_cavity_ml": round(ph.cavity_volume_ml, 2),
            "lv_identical_to_lv_only": bool(np.array_equal(lv.V, biv.lv.V)),
            **_quality([(biv.lv.V, biv.lv.F), (biv.rv.V, biv.rv.F)]),
            "lv_only_seconds": round(t_lv, 2), "biv_seconds": round(t_biv, 2), "time_ratio": round(t_biv / t_lv, 3)}


def biv_cycle_row(case: dict, root: str, frames=None) -> dict:
    """A cine case's row: the biventricular cycle's RVEDV, RVESV, RVEF and LVEF against ``truth.json``."""
    from ..biv import fit_biv_cycle
    from ..io.cine import read_cine_inputs
    from .real import _options

    views = read_cine_inputs(case["inputs"])
    t0 = time.perf_counter()
    # the frames are one whole cycle (the truth's ED is the last frame, its ES the tenth): the smoothness wraps
    r = fit_biv_cycle(views, _options(case), frames=frames, periodic=True)
    seconds = time.perf_counter() - t0
    fn = r.rv_function()
    cav = r.lv.volumes()["cavity_ml"]
    edv, esv = float(cav[r.lv.ed]), float(cav[r.lv.es])
    ef = 100.0 * (edv - esv) / edv
    with open(os.path.join(root, case["subject"], "truth.json")) as fh:
        tj = json.load(fh)
    ft = {int(f["frame"]): f for f in tj["frames"]}
    rv_err = [100.0 * (float(v) / ft[int(f)]["rv_ml"] - 1.0) for f, v in zip(r.frames, fn["rv_ml"])]
    return {"name": f"biv/{case['name']}", "frames": len(r.frames), "rvedv_ml": round(fn["rvedv_ml"], 3),
            "truth_rvedv_ml": tj["rvedv_ml"], "rvesv_ml": round(fn["rvesv_ml"], 3), "truth_rvesv_ml": tj["rvesv_ml"],
            "rvef_pct": round(fn["rvef_pct"], 3), "truth_rvef_pct": tj["rvef_pct"],
            "rvef_error_points": round(fn["rvef_pct"] - tj["rvef_pct"], 2),
            "ef_pct": round(ef, 3), "truth_ef_pct": tj["ef_pct"], "ef_error_points": round(ef - tj["ef_pct"], 2),
            "rv_gls_pct": round(fn["rv_gls_pct"], 3), "rv_frame_error_pct_max": round(float(np.max(np.abs(rv_err))), 2),
            "rv_frame_error_pct_mean": round(float(np.mean(np.abs(rv_err))), 2),
            "gar_rv_min": round(min(good_angle_ratio(x.V, x.F) for x in r.rv), 4),
            "seconds": round(seconds, 1), "rv_seconds": round(sum(x.seconds for x in r.rv), 3)}


def run_biv_benchmark(root, cases=None, phantom: bool = True, cycle: bool = False, repeat: int = 1):
    """Rows for every biventricular case of ``root`` (those whose subject has ``surfaces/``), the phantom and,
    with ``cycle``, the cine cases. ``cases``: names to run (default all of them)."""
    from .real import read_cases

    root = os.path.abspath(os.fspath(root))
    for c in read_cases(root):
        if cases is not None and c["name"] not in cases:
            continue
        if not glob.glob(os.path.join(root, c.get("subject", ""), "surfaces", "rv_endo_*.ply")):
            continue
        if c.get("kind") == "cycle":
            if cycle:
                yield biv_cycle_row(c, root)
        else:
            yield biv_case_row(c, root, repeat)
    if phantom and (cases is None or "phantom" in cases):
        yield biv_phantom_row(repeat)
