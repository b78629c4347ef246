"""End-to-end fits on the phantoms: seconds, objective evaluations per stage, Dice.

One JSON line per case: 5 short-axis slices only, 5 short-axis + 2 long-axis slices,
and a dense stack, each fitted with the default options (2 000-face template, GHD)
unless told otherwise. The 3-D Dice is against the dense truth (2 mm voxels) of the
same phantom.

Then (unless ``--no-cli``) the wall time of ``meshrecon fit`` as a subprocess, process
start, imports and outputs included, on the shipped 5-slice sample and on the dense stack
written as NIfTI: rows ``cli/sample_sax5`` and ``cli/dense``.

Run: ``python benchmarks/bench_fit.py [--cases sax5 dense] [--shifts none] [--occupancy vertex] [--no-cli]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.options import DEFAULT_STAGES, OCCUPANCIES, SHIFT_MODES
from meshrecon.io.volumes import write_labels
from meshrecon.lv.phantoms import dense_stack, end_diastole, lax_slice, sax_stack
from meshrecon.lv.sample_data import sample_paths
from meshrecon.outputs import fit_report

CASES = ("sax5", "sax5+lax2", "dense")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES))
    ap.add_argument("--shifts", choices=SHIFT_MODES, default="auto")
    ap.add_argument("--occupancy", choices=OCCUPANCIES, default="sdf")
    ap.add_argument("--faces", type=int, default=None, help="template faces (default: the fit's choice)")
    ap.add_argument("--quick", action="store_true", help="two short stages (a smoke run, not a measurement)")
    ap.add_argument("--no-cli", action="store_true", help="skip the subprocess wall-time rows")
    args = ap.parse_args(argv)
    ed = end_diastole()
    truth = dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    inputs = {
        "sax5": lambda: [sax_stack(ed, n_slices=5)],
        "sax5+lax2": lambda: [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")],
        "dense": lambda: [dense_stack(ed)],
    }
    stages = DEFAULT_STAGES[:2] if args.quick else DEFAULT_STAGES
    for name in args.cases:
        vols = inputs[name]()
        t0 = time.perf_counter()
        r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts=args.shifts, occupancy=args.occupancy,
                                        faces=args.faces, stages=stages))
        sec = time.perf_counter() - t0
        rep = fit_report(r)
        dice = round(mesh_dice(r.V, r.F, truth, 2), 4)
        versus = {}
        if args.occupancy != "sdf":  # the signed-distance fit of the same inputs, for the gap
            rs = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, shifts=args.shifts, stages=stages))
            d_sdf = round(mesh_dice(rs.V, rs.F, truth, 2), 4)
            versus = {"dice_3d_sdf": d_sdf, "dice_gap_to_sdf": round(dice - d_sdf, 4)}
        print(json.dumps({
            "name": f"fit/{name}", "faces": int(r.F.shape[0]), "points": rep["samples"]["points"],
            "occupancy": args.occupancy, "shifts": args.shifts,
            "seconds": round(sec, 3), "evaluations": rep["evaluations"],
            "evaluations_per_stage": {s["name"]: s["n_evals"] for s in rep["stages"]},
            "converged_per_stage": {s["name"]: s["converged"] for s in rep["stages"]},
            **({"beta_per_stage": [s["beta"] for s in rep["stages"]], "core_mm": rep["stages"][-1]["core_mm"]}
               if args.occupancy != "sdf" else {}),
            "dice_3d": dice, **versus, "dice_samples": round(rep["dice"]["overall"], 4),
            "gar": rep["gar"], "self_intersections": rep["mesh"]["self_intersections"], "converged": rep["converged"],
            "myocardium_ml": rep["volumes"]["myocardium_ml"], "true_myocardium_ml": round(ed.myocardial_volume_ml, 3),
        }), flush=True)

    if not args.no_cli:
        _cli_rows(ed, args)


def _cli_rows(ed, args):
    """``meshrecon fit`` as a user runs it: a fresh process, wall clock."""
    with tempfile.TemporaryDirectory() as tmp:
        dense = os.path.join(tmp, "dense.nii.gz")
        d = dense_stack(ed)
        write_labels(dense, d.labels, d.affine)
        for name, path in (("sample_sax5", sample_paths()["ed_sax"]), ("dense", dense)):
            out = os.path.join(tmp, f"out_{name}")
            cmd = [sys.executable, "-m", "meshrecon", "fit", path, "--preset", "ukbb", "--quiet", "--out", out,
                   "--occupancy", args.occupancy, "--shifts", args.shifts]
            t0 = time.perf_counter()
            p = subprocess.run(cmd, capture_output=True, text=True)
            sec = time.perf_counter() - t0
            if p.returncode != 0:
                raise SystemExit(f"bench_fit: {' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
            with open(os.path.join(out, "report.json")) as f:
                rep = json.load(f)
            print(json.dumps({
                "name": f"cli/{name}", "seconds_wall": round(sec, 3), "seconds_fit": rep["seconds"]["total"],
                "evaluations": rep["evaluations"], "stages_at_budget": rep["stages_at_budget"],
                "occupancy": args.occupancy, "shifts": args.shifts,
            }), flush=True)


if __name__ == "__main__":
    main()
