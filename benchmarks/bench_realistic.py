"""Fits on phantoms that look like real scans where it matters: a tilted, notched base, realistic planes.

One JSON line per case and input: ``meshrecon.lv.phantoms.realistic_case(seed)`` (the base
tilted 15-30 degrees with an outflow-tract notch, walls 6-12 mm, 6-12 short-axis planes
8-18 mm apart, 1.4-1.8 mm pixels, 2-5 long-axis planes), fitted from the short-axis stack
alone and with the long-axis planes (default options: what a user gets).

* ``dice_3d``: against the phantom's dense truth (2 mm voxels);
* ``cavity_error_pct``: fitted cavity against the phantom's (numerically integrated under
  the tilted base);
* ``base_tilt_true_deg`` / ``base_tilt_fit_deg``: the base plane's angle to the true long
  axis, of the phantom and of the plane through the fitted mesh's basal rim;
  ``base_normal_error_deg``: the angle between the two base normals;
* ``rim_tilt_true_deg`` / ``rim_tilt_error_deg`` / ``rim_normal_error_deg``: the same measure
  on both sides: the least-squares plane through the phantom's true rim (``Phantom.base_rim``,
  the notch included, as the fitted rim's plane includes it: 2-4 degrees off the base plane by
  itself), its tilt, and the fitted rim plane's tilt and normal against it;
* ``base_estimate_error_deg``: the base plane estimated from the labels (the rim's start)
  against the phantom's; ``base_free``: whether the rim's tilt was fitted (long-axis planes);
* ``converged_all``: every stage ended by its tolerance; ``stages_at_budget`` the others;
* with ``--shift-mm`` (breath-hold shifts of the short-axis slices, seeded by the case):
  ``shift_error_mm``, the RMS of estimated minus true shift over the slices with wall (from the
  short axis alone after removing the unobservable mean and trend from both, as in
  ``bench_shifts.py``), and ``dice_3d_gauge_aligned`` (the mesh moved back by that part).

Run: ``python benchmarks/bench_realistic.py [--seeds 0 1 2 3 4 5] [--base fit|none] [--sax-above-mm 16]
[--shift-mm 2]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.base_rim import plane_normal, rim_normal
from meshrecon.fitting.terms import cavity_volume
from meshrecon.lv.phantoms import dense_stack, realistic_case
from meshrecon.outputs import fit_report

from bench_shifts import gauge_part


def _angle(u, v) -> float:
    c = abs(float(np.dot(u, v)) / (np.linalg.norm(u) * np.linalg.norm(v)))
    return float(np.degrees(np.arccos(min(1.0, c))))


def _shift_scores(r, case, truth, lax: bool) -> dict:
    """Shift error and gauge-aligned Dice of a fit of ``case`` (module notes)."""
    if r.shifts is None:
        return {"shift_error_mm": None, "dice_3d_gauge_aligned": None}
    first = r.shifts["slices"][0]["input"]  # the short-axis stack is the first input
    rows = [row for row in r.shifts["slices"] if row["input"] == first and row["shifted"]]
    k = np.array([row["slice"] for row in rows])
    est = np.array([row["shift_world_mm"] for row in rows])
    true = case["shifts"][k]
    err = est - true
    V = r.V
    if not lax:  # the unobservable mean and trend of the slices that moved
        X = np.vander(k - k.mean(), 2)
        err = err - X @ np.linalg.lstsq(X, err, rcond=None)[0]
        V = r.V - gauge_part(case["sax"], true, k)(r.V)
    return {"rms_true_mm": round(float(np.sqrt(np.mean(np.sum(true**2, axis=1)))), 3),
            "shift_error_mm": round(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))), 3),
            "shift_error_gauge": "none" if lax else "mean+trend",
            "dice_3d_gauge_aligned": round(mesh_dice(V, r.F, truth, 2), 4)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2, 3, 4, 5])
    ap.add_argument("--base", choices=("fit", "none"), default="fit",
                    help="the basal rim's block (none: the rim perpendicular to the axis, the previous behaviour)")
    ap.add_argument("--sax-above-mm", type=float, default=None,
                    help="extend the short-axis stacks until a plane is this far above the base centre (default: "
                         "the phantoms' stacks, whose top plane is 6 mm below it)")
    ap.add_argument("--shift-mm", type=float, default=0.0,
                    help="RMS in-plane breath-hold shift of the short-axis slices (default 0: aligned)")
    args = ap.parse_args(argv)
    for seed in args.seeds:
        case = realistic_case(seed, sax_above_mm=args.sax_above_mm, shift_mm=args.shift_mm)
        ph = case["phantom"]
        truth = dense_stack(ph, spacing=(2.0, 2.0, 2.0))
        for name, vols in (("sax", [case["sax"]]), ("sax+lax", [case["sax"]] + case["lax"])):
            t0 = time.perf_counter()
            r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, base=args.base))
            sec = time.perf_counter() - t0
            rep = fit_report(r)
            cav = cavity_volume(r.V, r.template)[0] / 1000.0
            n_fit = rim_normal(r.V, r.template)
            n_rim = plane_normal(ph.base_rim())
            shifts = _shift_scores(r, case, truth, lax=name != "sax") if args.shift_mm > 0 else {}
            print(json.dumps({
                "name": f"realistic/{seed}/{name}", **case["geometry"],
                "seconds": round(sec, 2), "evaluations": rep["evaluations"],
                "converged_all": not rep["stages_at_budget"], "stages_at_budget": rep["stages_at_budget"],
                "dice_3d": round(mesh_dice(r.V, r.F, truth, 2), 4), "gar": rep["gar"],
                "cavity_ml": round(cav, 2), "cavity_true_ml": round(ph.cavity_volume_ml, 2),
                "cavity_error_pct": round(100.0 * (cav / ph.cavity_volume_ml - 1.0), 2),
                "base_tilt_true_deg": round(_angle(ph.base_normal, ph.long_axis), 2),
                "base_tilt_fit_deg": round(_angle(n_fit, ph.long_axis), 2),
                "base_normal_error_deg": round(_angle(n_fit, ph.base_normal), 2),
                "rim_tilt_true_deg": round(_angle(n_rim, ph.long_axis), 2),
                "rim_tilt_error_deg": round(abs(_angle(n_fit, ph.long_axis) - _angle(n_rim, ph.long_axis)), 2),
                "rim_normal_error_deg": round(_angle(n_fit, n_rim), 2),
                "base_estimate_error_deg": (round(_angle(r.base_plane.normal, ph.base_normal), 2)
                                            if r.base_plane is not None else None),
                "base_free": bool(r.base_plane is not None and r.base_plane.pixel_samples > 0), **shifts,
            }), flush=True)


if __name__ == "__main__":
    main()
