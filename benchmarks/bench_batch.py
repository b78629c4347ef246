"""A synthetic cohort on Dask: throughput with 1 and 2 workers, failures as rows, EF against the truth.

Writes a UK-Biobank-style cohort of phantoms (seeded sizes, poses, EF 35-70 %, short-axis
stacks 10 mm apart and 2- and 4-chamber slices), breaks two subjects (a corrupt file; the
myocardium label missing at ED), and runs ``meshrecon batch run`` with ``--workers 1`` and
``--workers 2`` (each on a fresh output folder), as a user would. One JSON line per run,
then one with the throughput ratio.

Run: ``python benchmarks/bench_batch.py [--subjects 16] [--workers 1 2]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import pandas as pd

from meshrecon.batch import scan_folder
from meshrecon.io.volumes import read_labels, write_labels
from meshrecon.lv.phantoms import write_phantom_cohort


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--subjects", type=int, default=16)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="meshrecon-bench-batch-") as tmp:
        truth = write_phantom_cohort(os.path.join(tmp, "data"), args.subjects, seed=7)
        names = sorted(truth)
        broken = {names[2]: "corrupt file", names[5]: "myocardium label missing"}
        with open(os.path.join(tmp, "data", names[2], "seg_sa_ES.nii.gz"), "wb") as fh:
            fh.write(b"\x1f\x8b broken")
        for f in os.listdir(os.path.join(tmp, "data", names[5])):
            if f.endswith("_ED.nii.gz"):
                p = os.path.join(tmp, "data", names[5], f)
                v = read_labels(p)
                write_labels(p, np.where(v.labels == 2, 0, v.labels), v.affine)
        df, _ = scan_folder(os.path.join(tmp, "data"), "ukbb")
        manifest = os.path.join(tmp, "manifest.csv")
        df.to_csv(manifest, index=False)
        seconds = {}
        for w in args.workers:
            out = os.path.join(tmp, f"out{w}")
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "meshrecon", "batch", "run", manifest, "--out", out,
                                   "--workers", str(w), "--quiet"], capture_output=True, text=True)
            seconds[w] = time.perf_counter() - t0
            t = pd.read_csv(os.path.join(out, "summary.csv"), keep_default_na=False)
            ok = t[t["status"] == "ok"]
            err = np.array([float(r["ef_pct"]) - truth[r["subject"]][2] for _, r in ok.iterrows()])
            print(json.dumps({
                "name": f"batch/workers{w}", "subjects": len(t), "workers": w, "exit_code": proc.returncode,
                "ok": int(len(ok)), "failed": int((t["status"] == "failed").sum()),
                "failed_reasons": {r["subject"]: r["reason"] for _, r in t[t["status"] == "failed"].iterrows()},
                "broken_on_purpose": broken, "seconds": round(seconds[w], 1),
                "subjects_per_minute": round(60 * len(t) / seconds[w], 2),
                "ef_abs_error_max": round(float(np.abs(err).max()), 2) if err.size else None,
                "ef_abs_error_mean": round(float(np.abs(err).mean()), 2) if err.size else None,
            }), flush=True)
        if 1 in seconds and 2 in seconds:
            print(json.dumps({"name": "batch/throughput_ratio_2_to_1", "ratio": round(seconds[1] / seconds[2], 2),
                              "cpu_count": os.cpu_count()}), flush=True)


if __name__ == "__main__":
    main()
