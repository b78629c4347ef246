"""End-to-end fits on the project's phantoms (the numbers the issue asks for)."""

import numpy as np
import pytest

from meshrecon.fitting import DEFAULT_STAGES, FitOptions, Stage, fit_labels
from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.lv.phantoms import sax_stack
from meshrecon.outputs import fit_report


FAST = (Stage("pose", 0, 4.0, 2000, 30), Stage("ghd-9", 9, 2.0, 3000, 30))


@pytest.fixture(scope="module")
def sparse_fit(phantom_fit):
    return phantom_fit("sax5")[0]


# Floors sit just under what these fits measure on the reference machine (AVX2), so that a
# regression of half a Dice point fails: measured 3-D Dice 0.9786 (five slices), 0.9892 (dense),
# 0.9811 (with two long-axis planes); Dice on the labelled points 0.9927, GAR 0.998, 145
# evaluations, wall volume within 0.4 % (benchmarks/bench_fit.py prints the same cases).
def test_five_short_axis_slices(sparse_fit, truth, ed):
    r = sparse_fit
    assert mesh_dice(r.V, r.F, truth, 2) >= 0.974
    rep = fit_report(r)
    assert rep["gar"] >= 0.99 and rep["mesh"]["self_intersections"] == 0
    assert rep["dice"]["overall"] >= 0.988
    assert rep["evaluations"] <= 220  # quasi-Newton: 145 evaluations
    assert [s["name"] for s in rep["stages"]] == [s.name for s in DEFAULT_STAGES]
    assert rep["volumes"]["myocardium_ml"] == pytest.approx(ed.myocardial_volume_ml, rel=0.015)
    assert rep["converged"]


def test_dense_stack(phantom_fit, truth):
    r = phantom_fit("dense")[0]
    assert mesh_dice(r.V, r.F, truth, 2) >= 0.984
    assert fit_report(r)["gar"] >= 0.99


def test_short_and_long_axis_inputs_together(phantom_fit, truth):
    r, vols = phantom_fit("sax5+lax")
    assert mesh_dice(r.V, r.F, truth, 2) >= 0.976
    assert len(fit_report(r)["dice"]["per_input"]) == 3


def test_deterministic_for_a_seed(ed):
    vol = [sax_stack(ed, n_slices=5)]
    a = fit_labels(vol, FitOptions(myo=2, cavity=1, rv=3, stages=FAST))
    b = fit_labels(vol, FitOptions(myo=2, cavity=1, rv=3, stages=FAST))
    np.testing.assert_array_equal(a.V, b.V)


# 3-D Dice floors of the two-stage FAST schedule (the template at its initial pose scores 0.81),
# 0.005 under what it measures: coord 0.9117, mma 0.8751, scipy 0.8735, the quadratures with their
# schedule (beta, core, 4 000 faces for the vertex one) 0.9714 and 0.9803. (Earlier: with uniform
# negatives the first three were 0.923, 0.912, 0.911; with beta = 6 / softness and no core the
# quadratures 0.962 and 0.959.)
VARIANT_FLOORS = {"coord": 0.907, "mma": 0.870, "scipy": 0.868, "vertex-quadrature": 0.966, "face-quadrature": 0.975}


@pytest.mark.parametrize("kw", [dict(model="coord"), dict(optimizer="mma"), dict(optimizer="scipy"),
                                dict(occupancy="vertex"), dict(occupancy="face")],
                         ids=list(VARIANT_FLOORS))
def test_other_models_optimisers_and_occupancies_fit(ed, truth, kw, request):
    r = fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, stages=FAST, shifts="none", **kw))
    rep = fit_report(r)
    assert mesh_dice(r.V, r.F, truth, 2) >= VARIANT_FLOORS[request.node.callspec.id]
    assert rep["mesh"]["self_intersections"] == 0  # no fold, no wall through the other
    for st in rep["stages"]:  # every stage improved its own objective
        assert st["loss_end"] < st["loss_start"]
    if kw.get("optimizer") == "mma":
        assert any("constraints" in s for s in rep["stages"][1:])


def test_cavity_volume_bounds_pull_the_cavity_into_range(ed, sparse_fit):
    free = fit_report(sparse_fit)["volumes"]["cavity_ml"]
    lo = free + 6.0
    r = fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, cavity_volume_ml=(lo, lo + 5.0)))
    bounded = fit_report(r)["volumes"]["cavity_ml"]
    assert bounded >= lo - 0.5  # a penalty: measured 106.4 ml for a band from 106.6 (free: 100.6)
    with pytest.raises(ValueError, match="cavity_volume_ml"):
        FitOptions(myo=2, cavity_volume_ml=(10.0, 5.0))


def test_a_stage_stopped_by_its_budget_is_reported_and_warned(ed, tmp_path, capsys):
    short = (Stage("pose", 0, 4.0, 2000, 30), Stage("ghd-9", 9, 2.0, 3000, 4))
    r = fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, stages=short, shifts="none"))
    rep = fit_report(r)
    assert rep["stages_at_budget"] == ["ghd-9"] and not rep["stages"][1]["converged"]
    assert [w for w in rep["warnings"] if w.startswith("stage ghd-9: stopped at its budget of 4 evaluations")]
    assert not [w for w in rep["warnings"] if w.startswith("stage pose")]
