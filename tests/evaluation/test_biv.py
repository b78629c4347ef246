"""The biventricular benchmark (:mod:`meshrecon.evaluation.biv`, ``benchmarks/bench_biv.py``) on the real patient: the
shipped ``data_samples/real`` end-diastole, its 6 + 5 planes, against biv-me's RV endocardium and the dense labels."""

import json
import os
import subprocess
import sys

import pytest
from _paths import ROOT
from _real import REAL


@pytest.mark.slow
def test_bench_biv_on_the_real_patient_at_end_diastole():
    out = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", "bench_biv.py"), "--root", str(REAL),
                          "--cases", "bivme_patient1_ED_sax6_lax5", "--no-phantom"], capture_output=True, text=True,
                         check=True, timeout=600).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert [r["name"] for r in rows] == ["biv/bivme_patient1_ED_sax6_lax5"]
    r = rows[0]
    # measured (bench_biv.py, one thread): RV Dice 0.9428, volume -0.52 %, mean distance 1.00 mm, HD95 3.23 mm
    assert r["rv_dice_3d"] > 0.940, r
    assert abs(r["rv_error_pct"]) < 1.5, r
    assert r["rv_mean_distance_mm"] < 1.05 and r["rv_hd95_mm"] < 3.5, r
    assert r["lv_dice_3d"] > 0.918, r  # 0.9227: the LV-only fit's, the RV fitted around it
    assert r["biv_seconds"] > r["lv_only_seconds"] and r["time_ratio"] > 1.0, r
    assert r["watertight"] and r["gar_rv"] >= 0.99 and r["gar_min"] >= 0.95, r
