"""The paper's quadratures as a fit's occupancy: their schedule, and fits that converge."""

import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import SignedDistance, SoftOccupancy
from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.fitting import FitOptions, Stage, fit_labels
from meshrecon.fitting.stages import (CORE_FRACTION, QUADRATURE_BETA_MIN, QUADRATURE_BUDGET, dipole_spacing,
                                   occupancy_model, stage_budget)
from meshrecon.fitting.options import DEFAULT_STAGES
from meshrecon.lv.phantoms import sax_stack
from meshrecon.outputs import fit_report


def test_the_schedule_sets_beta_from_the_softness_and_a_core_from_the_spacing():
    betas = [occupancy_model("vertex", s.softness, 4.0).beta for s in DEFAULT_STAGES]
    assert betas == [6.0, 6.0, 8.0, 16.0, 30.0]
    assert min(betas) == QUADRATURE_BETA_MIN
    occ = occupancy_model("face", 0.4, 4.0)
    assert isinstance(occ, SoftOccupancy) and occ.model.name == "face" and occ.model.core == CORE_FRACTION * 4.0
    assert occ.model.method == "compiled"  # exact sums: the tree's plan changes would make the objective jump
    assert occupancy_model("vertex", 0.4).model.core == 0.0  # no spacing: the paper's kernel
    sdf = occupancy_model("sdf", 0.4, 4.0)
    assert isinstance(sdf, SignedDistance) and sdf.tau == 0.4


def test_dipole_spacing_is_the_root_of_the_area_per_dipole():
    V, F = _meshes.icosphere(3)
    V = 10.0 * V  # radius 10: area close to 400 pi
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    assert dipole_spacing(V, F, "face") == pytest.approx(np.sqrt(area / F.shape[0]))
    assert dipole_spacing(V, F, "vertex") == pytest.approx(np.sqrt(area / V.shape[0]))
    assert dipole_spacing(2 * V, F, "vertex") == pytest.approx(2 * dipole_spacing(V, F, "vertex"))  # in mm


def test_quadrature_stages_get_a_larger_budget():
    st = DEFAULT_STAGES[-1]
    assert stage_budget(FitOptions(myo=2), st) == st.maxeval
    assert stage_budget(FitOptions(myo=2, occupancy="face"), st) == QUADRATURE_BUDGET * st.maxeval


def test_a_quadrature_fit_records_its_schedule(ed):
    stages = (Stage("pose", 0, 4.0, 2000, 20), Stage("ghd-9", 9, 1.5, 3000, 20))
    r = fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, occupancy="face", stages=stages,
                                                          shifts="none"))
    rep = fit_report(r)
    spacing = dipole_spacing(r.V, r.F, "face")
    for rec, beta in zip(rep["stages"], (6.0, 8.0)):
        assert rec["beta"] == beta
        assert rec["core_mm"] == pytest.approx(CORE_FRACTION * spacing, rel=0.1)  # of the stage's starting mesh
    sdf = fit_report(fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, stages=stages[:1], shifts="none")))
    assert "beta" not in sdf["stages"][0] and "core_mm" not in sdf["stages"][0]


@pytest.mark.slow
@pytest.mark.parametrize("occupancy", ["vertex", "face"])
def test_the_paper_quadratures_converge_and_reach_the_signed_distance_dice(phantom_fit, truth, occupancy):
    sdf, vols = phantom_fit("sax5")
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, occupancy=occupancy))
    rep = fit_report(r)
    assert [s["converged"] for s in rep["stages"]] == [True] * len(DEFAULT_STAGES), rep["stages_at_budget"]
    assert not rep["stages_at_budget"] and rep["converged"]
    # bench_fit.py measured the gap at -0.0008 (vertex) and +0.0005 (face) on this phantom
    assert mesh_dice(r.V, r.F, truth, 2) >= mesh_dice(sdf.V, sdf.F, truth, 2) - 0.003
    assert rep["gar"] >= 0.95 and rep["mesh"]["self_intersections"] == 0
