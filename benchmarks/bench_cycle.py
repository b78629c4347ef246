"""A whole cardiac cycle of the dynamic phantom: volume, EF and strain errors, and the cost.

The phantom (``meshrecon.lv.phantoms.cardiac_cycle``): 25 frames, ES at 35 % of the
cycle, analytic cavity volume per frame, a myocardium of constant volume, longitudinal
shortening and radial contraction with analytic global strains; sliced as a 10 mm
short-axis cine stack (10 planes) and two long-axis cine slices (4- and 2-chamber) on
fixed planes.

One JSON line per setting: ``joint`` (frame-by-frame warm starts, then the joint refinement
of all frames with periodic temporal smoothness and the myocardial volume held to the
cycle's mean), ``frame_by_frame`` (the warm-started fits alone, each holding the wall volume
to frame 0's), ``free`` (as ``joint`` without incompressibility); with ``--shift-mm`` the
short-axis slices carry breath-hold shifts (the same in every frame), which ``joint``
estimates once for all frames and ``frame_by_frame`` per frame (``shift_error_mm``: RMS over
the shifted slices and the frames of estimated minus true); then one line for a cold
single-frame fit of the ED frame (the cost reference), and the ratio of the cycle's time to it.

* ``cavity_error_pct_max``: largest relative error of the fitted cavity volume over the frames;
* ``myocardium_range_pct``: (max - min) / mean of the fitted myocardial volume;
* ``ef_error``, ``gls_error``, ``gcs_error``: absolute errors in percentage points
  (peak strains, endocardial; the mid-wall ones are printed too).

Run: ``python benchmarks/bench_cycle.py [--frames 25] [--settings joint frame_by_frame free]``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from meshrecon.cycle import fit_cycle
from meshrecon.cycle import fit as cycle_fit
from meshrecon.cycle.fit import JOINT_SMOOTHNESS
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.lv.phantoms import breath_hold_shifts, cardiac_cycle, cine_lax, cine_stack, cycle_strains, end_diastole
from meshrecon.outputs import fit_report
from meshrecon.outputs.cycle import cycle_report


SETTINGS = ("joint", "frame_by_frame", "free")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=25)
    ap.add_argument("--settings", nargs="+", choices=SETTINGS, default=list(SETTINGS))
    ap.add_argument("--smoothness", type=float, default=JOINT_SMOOTHNESS, help="temporal smoothness weight (joint)")
    ap.add_argument("--joint-maxeval", type=int, default=None, help="evaluation budget of the joint refinement")
    ap.add_argument("--shift-mm", type=float, default=0.0,
                    help="breath-hold shifts (RMS mm) of the short-axis slices, the same in every frame")
    args = ap.parse_args(argv)
    if args.joint_maxeval is not None:
        cycle_fit.JOINT_STAGE = replace(cycle_fit.JOINT_STAGE, maxeval=args.joint_maxeval)
    ph = cardiac_cycle(end_diastole(), args.frames)
    views = [cine_stack(ph, n_slices=10, slice_spacing=10.0, shift_mm=args.shift_mm, seed=3), cine_lax(ph, "4ch"),
             cine_lax(ph, "2ch")]
    true_shifts = breath_hold_shifts(ph[0], 10, args.shift_mm, seed=3)
    options = FitOptions(myo=2, cavity=1, rv=3)
    cav = np.array([p.cavity_volume_ml for p in ph])
    ef = 100.0 * (cav.max() - cav.min()) / cav.max()
    exact = cycle_strains(ph)
    t0 = time.perf_counter()
    cold = fit_labels([v[0] for v in views], options)
    cold_s = time.perf_counter() - t0
    for setting in args.settings:
        t0 = time.perf_counter()
        res = fit_cycle(views, options, incompressibility=setting != "free", joint=setting != "frame_by_frame",
                        periodic=True, smoothness_weight=args.smoothness)  # the phantom's frames: one whole cycle
        sec = time.perf_counter() - t0
        rep = cycle_report(res)
        fitted = np.array([f["cavity_ml"] for f in rep["frames"]])
        shift_err = None
        if args.shift_mm > 0:  # RMS over the shifted slices and the frames of estimated minus true (absolute:
            # the long-axis slices fix the gauge); slices without myocardium are not shifted and not counted
            err = [np.subtract(row["shift_world_mm"], true_shifts[row["slice"]])
                   for r in res.results for row in r.shifts["slices"] if row["shifted"]]
            shift_err = round(float(np.sqrt(np.mean(np.sum(np.square(err), axis=1)))), 3)
        print(json.dumps({
            "name": f"cycle/{setting}", "frames": args.frames, "views": "sax10@10mm+lax2",
            **({"smoothness": args.smoothness, "joint_maxeval": cycle_fit.JOINT_STAGE.maxeval}
               if setting != "frame_by_frame" else {}),
            "seconds": round(sec, 2), "seconds_per_frame": round(sec / args.frames, 2),
            "ratio_to_cold_fit": round(sec / cold_s, 2), "evaluations": rep["evaluations"],
            "evaluations_first_frame": rep["frames"][0]["evaluations"],
            "evaluations_per_later_frame": round(float(np.mean([f["evaluations"] for f in rep["frames"][1:]])), 1),
            "cavity_error_pct_max": round(float(100 * np.abs(fitted / cav - 1).max()), 3),
            "myocardium_range_pct": rep["myocardium_ml_range_pct"],
            "ef_pct": rep["ef_pct"], "ef_true": round(ef, 3), "ef_error": round(abs(rep["ef_pct"] - ef), 3),
            "ed_frame": rep["ed_frame"], "es_frame": rep["es_frame"], "es_true": int(np.argmin(cav)),
            "gls_pct": rep["gls_pct"], "gls_true": round(float(exact["gls_endo"].min()), 3),
            "gls_error": round(abs(rep["gls_pct"] - float(exact["gls_endo"].min())), 3),
            "gcs_pct": rep["gcs_pct"], "gcs_true": round(float(exact["gcs_endo"].min()), 3),
            "gcs_error": round(abs(rep["gcs_pct"] - float(exact["gcs_endo"].min())), 3),
            "gls_mid_error": round(abs(rep["gls_mid_pct"] - float(exact["gls_mid"].min())), 3),
            "gcs_mid_error": round(abs(rep["gcs_mid_pct"] - float(exact["gcs_mid"].min())), 3),
            "stages_at_budget": sum(len(f["stages_at_budget"]) for f in rep["frames"]),
            **({"shift_mm": args.shift_mm, "shift_error_mm": shift_err,
                "shifts_shared": any("shifts shared by all frames" in n for n in res.notes)} if args.shift_mm > 0 else {}),
        }), flush=True)
    print(json.dumps({"name": "cycle/cold_single_frame", "seconds": round(cold_s, 2),
                      "evaluations": fit_report(cold)["evaluations"]}), flush=True)


if __name__ == "__main__":
    main()
