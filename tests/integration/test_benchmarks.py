"""The benchmark scripts run and print one JSON object per line (on tiny sizes here)."""

import json
import os
import subprocess
import sys

import pytest
from _paths import ROOT


BENCH = os.path.join(ROOT, "benchmarks")


def _lines(script, *args):
    out = subprocess.run([sys.executable, os.path.join(BENCH, script), *args], capture_output=True, text=True,
                         check=True, timeout=300).stdout
    rows = [json.loads(line) for line in out.splitlines() if line.strip()]
    assert rows and all("name" in r for r in rows)
    return rows


def test_bench_dipoles_compares_strategies():
    rows = _lines("bench_dipoles.py", "--sources", "300", "--points", "2000", "--repeat", "1",
                  "--methods", "compiled", "dense", "fmm")
    assert [r["name"].split("/")[1] for r in rows] == ["compiled", "dense", "fmm"]
    assert all(r["pairs"] == 600000 and r["seconds"] > 0 for r in rows)
    assert rows[1]["max_relative_difference_to_first"] < 1e-12  # dense vs compiled: rounding only
    assert rows[2]["max_relative_difference_to_first"] < 1e-4  # FMM at eps 1e-6


def test_bench_occupancy_rows_and_scaling():
    rows = _lines("bench_occupancy.py", "--faces", "800", "--points", "1000", "2000", "--repeat", "1")
    timed = [r for r in rows if r["name"].startswith("occupancy_value_and_gradient/")]
    models = {"vertex/compiled", "vertex/tree", "face/compiled", "face/tree", "sdf"}
    assert {r["name"].split("/", 1)[1] for r in timed} == models
    assert all(r["points"] in (1000, 2000) and r["seconds"] > 0 and r["ratio_to_fast_winding_number"] > 0 for r in timed)
    for r in timed:  # the tree rows say how far they are from the exact sums
        if r["name"].endswith("/tree"):
            assert r["method"] == "tree" and 0 < r["relative_error_value"] < 1e-3 and r["relative_error_gradient"] < 1e-2
        else:
            assert "relative_error_value" not in r
    scaling = {r["name"]: r for r in rows if r["name"].startswith("occupancy_scaling/")}
    assert set(scaling) == {f"occupancy_scaling/{m}" for m in models}
    assert all(r["points"] == [1000, 2000] and len(r["seconds"]) == 2 for r in scaling.values())


def test_bench_basis_is_orthonormal():
    rows = _lines("bench_basis.py", "--faces", "800", "--modes", "16", "--repeat", "1")
    assert rows[0]["name"] == "mixed_laplacian+basis" and rows[0]["modes"] == 16
    assert rows[0]["orthonormality_error"] < 1e-10 and rows[0]["seconds"] > 0


def test_bench_fit_reports_a_fit():
    """The documented fit table (docs/benchmarks.md) comes from this script: a quick run must produce a real, scored fit."""
    rows = _lines("bench_fit.py", "--cases", "sax5", "--quick", "--faces", "800", "--shifts", "none", "--no-cli")
    r = rows[0]
    assert r["name"] == "fit/sax5" and r["faces"] < 900 and r["evaluations"] == sum(r["evaluations_per_stage"].values())
    assert r["dice_3d"] > 0.886 and r["self_intersections"] == 0  # measured 0.8914 (two quick stages)


@pytest.mark.slow
def test_bench_cycle_scores_a_short_cycle():
    rows = _lines("bench_cycle.py", "--frames", "3", "--settings", "joint")
    r, cold = rows
    assert r["name"] == "cycle/joint" and r["frames"] == 3 and cold["name"] == "cycle/cold_single_frame"
    # measured: cavities within 2.08 %, wall volume range 0.05 %, EF error 1.34, GLS 0.78, GCS 0.01 points
    # (the time ratio to a cold fit is the benchmark's to report, not a test's: it moves with the machine's load)
    assert r["cavity_error_pct_max"] < 2.6 and r["myocardium_range_pct"] < 0.3 and r["ratio_to_cold_fit"] > 0
    assert abs(r["ef_error"]) < 1.8 and abs(r["gls_error"]) < 1.2 and abs(r["gcs_error"]) < 0.5


@pytest.mark.slow
def test_bench_realistic_scores_a_case():
    rows = _lines("bench_realistic.py", "--seeds", "2")
    assert [r["name"] for r in rows] == ["realistic/2/sax", "realistic/2/sax+lax"]
    # measured: 3-D Dice 0.9695 / 0.9791, base normal within 1.84 / 0.48 degrees, cavity +2.4 / +0.2 % (with the
    # cavity label's term; without it 0.9704 / 0.9788, 1.02 / 0.57 degrees, -1.5 / -0.7 %)
    assert [r["dice_3d"] > floor for r, floor in zip(rows, (0.965, 0.974))] == [True, True], rows
    assert all(15 <= r["base_tilt_true_deg"] <= 30 and r["base_normal_error_deg"] < 2.3 and
               abs(r["cavity_error_pct"]) < 2.9 for r in rows), rows


def test_bench_volume_rows():
    """The accuracy rows at the issue's floors (transmural 0.02 RMS, helix 3 degrees, second order) and one
    fit through every file format (the real cases and the cycle are left out here)."""
    pytest.importorskip("gmsh")
    rows = _lines("bench_volume.py", "--edge", "2.5", "--skip", "cycle", "--real-cases")
    by = {r["name"]: r for r in rows}
    assert min(by["laplace_convergence"]["order"]) > 1.8
    assert by["shell"]["transmural_rms"] < 0.02 and by["shell"]["helix_rms_deg_away_from_base"] < 3.0
    fit = by["fit"]
    assert fit["case"] == "sample_ed_sax" and fit["inverted"] == 0 and fit["min_dihedral_deg"] >= 10.0
    assert abs(fit["volume_error_pct"]) < 0.5 and set(fit["seconds"]) == {"meshing", "laplace", "fibres", "writing"}
