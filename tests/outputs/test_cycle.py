"""What a cycle leaves behind, from Python: its report (clinical numbers, every frame's row), its curves
table and its folder of per-frame meshes, the sequence and the curves."""

import numpy as np
import pytest

from meshrecon.cycle import fit_cycle
from meshrecon.fitting import FitOptions
from meshrecon.fitting.options import Stage
from meshrecon.io.meshes import read_mesh
from meshrecon.lv.phantoms import cardiac_cycle, cine_stack
from meshrecon.outputs.cycle import CURVE_COLUMNS, curves_table, cycle_report, write_cycle_outputs

FAST = (Stage("pose", 0, 4.0, 2000, 15), Stage("ghd-9", 9, 2.0, 3000, 20), Stage("ghd-fine", -1, 0.75, 4000, 20))


@pytest.fixture(scope="module")
def cycle(ed):
    ph = cardiac_cycle(ed, 3)
    views = [cine_stack(ph, n_slices=6)]
    return fit_cycle(views, FitOptions(myo=2, cavity=1, rv=3, stages=FAST, shifts="none"), joint=False), ph


def test_the_report_of_a_cycle(cycle):
    res, ph = cycle
    rep = cycle_report(res)
    assert [row["frame"] for row in rep["frames"]] == [0, 1, 2] and rep["ed_frame"] == 0
    cav = res.volumes()["cavity_ml"]
    assert rep["edv_ml"] == pytest.approx(cav[res.ed], abs=1e-3) and rep["esv_ml"] == pytest.approx(cav[res.es], abs=1e-3)
    assert rep["ef_pct"] == pytest.approx(100 * (rep["edv_ml"] - rep["esv_ml"]) / rep["edv_ml"], abs=1e-2)
    assert rep["evaluations"] == sum(row["evaluations"] for row in rep["frames"])
    assert len(rep["aha"]) == 17 and rep["self_intersecting_frames"] == []
    table = curves_table(rep)
    assert list(table.columns) == list(CURVE_COLUMNS) and len(table) == 3


def test_the_folder_of_a_cycle(cycle, tmp_path):
    res, _ = cycle
    rep = write_cycle_outputs(res, str(tmp_path / "c"), animation=False)
    names = {p.name for p in (tmp_path / "c").iterdir()}
    assert {"frames", "cycle.npz", "curves.csv", "curves.png", "report.json"} <= names and "animation.gif" not in names
    meshes = [read_mesh(tmp_path / "c" / "frames" / f"mesh_{k:03d}.ply") for k in range(3)]
    assert all(np.array_equal(m.F, res.F) for m in meshes)
    with np.load(tmp_path / "c" / "cycle.npz") as z:
        np.testing.assert_allclose(z["vertices"], res.vertices, atol=1e-9)
    assert rep["ef_pct"] == pytest.approx(cycle_report(res)["ef_pct"])
