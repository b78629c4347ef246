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
                          "--no-phantom"], capture_output=True, text=True, check=True, timeout=600).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert [r["name"] for r in rows] == ["biv/bivme_patient1_ED_sax6_lax5"]
    r = rows[0]
    # measured (bench_biv.py on ../shared/real): RV Dice 0.9447, volume -0.65 %, mean distance 0.98 mm, HD95 3.1 mm
    assert r["rv_dice_3d"] > 0.940, r
    assert abs(r["rv_error_pct"]) < 1.5, r
    assert r["rv_mean_distance_mm"] < 1.05 and r["rv_hd95_mm"] < 3.5, r
    assert r["lv_dice_3d_biv"] == r["lv_dice_3d_lv_only"] > 0.918, r  # the LV is the LV-only fit's: 0.9227
    assert r["watertight"] and r["gar_rv"] >= 0.99 and r["gar_min"] >= 0.95, r
