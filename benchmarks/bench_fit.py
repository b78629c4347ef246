"""End-to-end fits on the phantoms: seconds, objective evaluations per stage, Dice.

One JSON line per case: 5 short-axis slices only, 5 short-axis + 2 long-axis slices,
and a dense stack, each fitted with the default options (2 000-face template, GHD).
The 3-D Dice is against the dense truth (2 mm voxels) of the same phantom.

Run: ``python benchmarks/bench_fit.py``.
"""

from __future__ import annotations

import json
import time

from meshrecon.fitting.fit import FitOptions, fit_labels
from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.lv.phantoms import dense_stack, end_diastole, lax_slice, sax_stack


def main():
    ed = end_diastole()
    truth = dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    cases = {
        "sax5": [sax_stack(ed, n_slices=5)],
        "sax5+lax2": [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")],
        "dense": [dense_stack(ed)],
    }
    for name, vols in cases.items():
        t0 = time.perf_counter()
        r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3))
        sec = time.perf_counter() - t0
        rep = r.report()
        print(json.dumps({
            "name": f"fit/{name}", "faces": int(r.F.shape[0]), "points": rep["samples"]["points"],
            "seconds": round(sec, 3), "evaluations": rep["evaluations"],
            "evaluations_per_stage": {s["name"]: s["n_evals"] for s in rep["stages"]},
            "dice_3d": round(mesh_dice(r.V, r.F, truth, 2), 4), "dice_samples": round(rep["dice"]["overall"], 4),
            "gar": rep["gar"], "watertight": rep["mesh"]["watertight"], "converged": rep["converged"],
            "myocardium_ml": rep["volumes"]["myocardium_ml"], "true_myocardium_ml": round(ed.myocardial_volume_ml, 3),
        }), flush=True)


if __name__ == "__main__":
    main()
