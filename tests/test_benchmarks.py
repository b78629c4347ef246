"""The benchmark scripts run and print one JSON object per line (on tiny sizes here)."""

import json
import os
import subprocess
import sys

import pytest

BENCH = os.path.join(os.path.dirname(__file__), os.pardir, "benchmarks")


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


@pytest.mark.parametrize("script,args,name", [
    ("bench_occupancy.py", ["--faces", "800", "--points", "1000", "2000", "--repeat", "1"], "occupancy_scaling/face"),
    ("bench_basis.py", ["--faces", "800", "--modes", "16", "--repeat", "1"], "mixed_laplacian+basis"),
])
def test_bench_scripts_run(script, args, name):
    rows = _lines(script, *args)
    assert any(r["name"] == name for r in rows)
