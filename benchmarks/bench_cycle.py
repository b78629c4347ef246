"""A whole cardiac cycle of the dynamic phantom: volume, EF and strain errors, and the cost.

The phantom (``meshrecon.lv.phantoms.cardiac_cycle``): 25 frames, ES at 35 % of the
cycle, analytic cavity volume per frame, a myocardium of constant volume, longitudinal
shortening and radial contraction with analytic global strains; sliced as a 10 mm
short-axis cine stack (10 planes) and two long-axis cine slices (4- and 2-chamber) on
fixed planes.

One JSON line per setting: with and without the incompressibility term; then one line
for a cold single-frame fit of the ED frame (the cost reference), and the ratio of the
cycle's time to it.

* ``cavity_error_pct_max``: largest relative error of the fitted cavity volume over the frames;
* ``myocardium_range_pct``: (max - min) / mean of the fitted myocardial volume;
* ``ef_error``, ``gls_error``, ``gcs_error``: absolute errors in percentage points
  (peak strains, endocardial; the mid-wall ones are printed too).

Run: ``python benchmarks/bench_cycle.py [--frames 25] [--settings incompressible free]``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from meshrecon.cycle import fit_cycle
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.lv.phantoms import cardiac_cycle, cine_lax, cine_stack, cycle_strains, end_diastole


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=25)
    ap.add_argument("--settings", nargs="+", choices=("incompressible", "free"), default=["incompressible", "free"])
    args = ap.parse_args(argv)
    ph = cardiac_cycle(end_diastole(), args.frames)
    views = [cine_stack(ph, n_slices=10, slice_spacing=10.0), cine_lax(ph, "4ch"), cine_lax(ph, "2ch")]
    options = FitOptions(myo=2, cavity=1, rv=3)
    cav = np.array([p.cavity_volume_ml for p in ph])
    ef = 100.0 * (cav.max() - cav.min()) / cav.max()
    exact = cycle_strains(ph)
    t0 = time.perf_counter()
    cold = fit_labels([v[0] for v in views], options)
    cold_s = time.perf_counter() - t0
    for setting in args.settings:
        t0 = time.perf_counter()
        res = fit_cycle(views, options, incompressibility=setting == "incompressible")
        sec = time.perf_counter() - t0
        rep = res.report()
        fitted = np.array([f["cavity_ml"] for f in rep["frames"]])
        print(json.dumps({
            "name": f"cycle/{setting}", "frames": args.frames, "views": "sax10@10mm+lax2",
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
        }), flush=True)
    print(json.dumps({"name": "cycle/cold_single_frame", "seconds": round(cold_s, 2),
                      "evaluations": cold.report()["evaluations"]}), flush=True)


if __name__ == "__main__":
    main()
