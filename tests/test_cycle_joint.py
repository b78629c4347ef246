"""The joint refinement of a cycle: coupling terms, the whole objective's gradient, a short joint fit."""

from dataclasses import replace

import numpy as np
import pytest

import _meshes
from meshrecon.cycle import fit_cycle
from meshrecon.cycle.fit import JOINT_STAGE
from meshrecon.cycle.joint import (
    REFERENCE_FRAMES,
    CycleIncompressibilityTerm,
    CycleObjective,
    TemporalSmoothnessTerm,
    second_difference,
)
from meshrecon.fitting import FitOptions
from meshrecon.fitting.fit import fit_setup, initial_state, stage_problem
from meshrecon.geometry import enclosed_volume
from meshrecon.lv.phantoms import cardiac_cycle, cine_lax, cine_stack
from meshrecon.testing import check_gradient


def _trajectories(T=6, seed=0):
    V, F = _meshes.bumpy_sphere(level=1, seed=seed, amplitude=0.05)
    rng = np.random.default_rng(seed)
    phase = 2 * np.pi * np.arange(T) / T
    Vs = np.stack([V * (1.0 + 0.2 * np.sin(p)) + 0.02 * rng.normal(size=V.shape) for p in phase])
    return Vs, F


@pytest.mark.parametrize("periodic", [False, True])
def test_second_difference_and_its_adjoint(periodic):
    from meshrecon.cycle.joint import _second_difference_vjp

    rng = np.random.default_rng(1)
    X = rng.normal(size=(7, 5, 3))
    D = second_difference(X, periodic)
    assert D.shape == ((7, 5, 3) if periodic else (5, 5, 3))
    np.testing.assert_allclose(D[0], X[1] - 2 * X[0] + X[-1] if periodic else X[2] - 2 * X[1] + X[0])
    Y = rng.normal(size=D.shape)
    # <D X, Y> = <X, D^T Y>
    assert np.sum(D * Y) == pytest.approx(np.sum(X * _second_difference_vjp(Y, 7, periodic)), rel=1e-12)
    line = np.arange(7.0)[:, None, None] * np.ones((7, 5, 3))  # uniform motion has no acceleration
    assert np.abs(second_difference(line, False)).max() == 0.0


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_temporal_smoothness_gradient(periodic, scale):
    Vs, _ = _trajectories()
    term = TemporalSmoothnessTerm(1e-2, periodic)
    check_gradient(lambda x: term(x), Vs * scale, name="smoothness").raise_if_failed()


def test_temporal_smoothness_costs_a_motion_the_same_at_any_frame_count():
    # a discretised integral of |acceleration|^2: refining the sampling of one smooth motion
    # leaves the penalty (nearly) unchanged; the plain sum of squares would fall like 1/T^3
    V, _ = _meshes.bumpy_sphere(level=1, seed=0, amplitude=0.05)

    def cost(T):
        Vs = np.stack([V * (1.0 + 0.2 * np.sin(2 * np.pi * k / T)) for k in range(T)])
        return TemporalSmoothnessTerm(1.0, periodic=True)(Vs)[0]

    assert cost(50) == pytest.approx(cost(REFERENCE_FRAMES), rel=0.02)
    assert cost(100) == pytest.approx(cost(REFERENCE_FRAMES), rel=0.02)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_cycle_incompressibility_gradient(scale):
    Vs, F = _trajectories()
    term = CycleIncompressibilityTerm(F, 20.0)
    check_gradient(lambda x: term(x), Vs * scale, name="cycle incompressibility").raise_if_failed()
    same = np.stack([Vs[0]] * 4)  # equal volumes: no penalty, no gradient
    v, g = term(same)
    assert v == 0.0 and np.abs(g).max() < 1e-12
    vols = np.array([enclosed_volume(V, F) for V in Vs])
    assert term(Vs)[0] == pytest.approx(20.0 * np.sum((vols / vols.mean() - 1) ** 2))


@pytest.fixture(scope="module")
def cycle_views(ed):
    ph = cardiac_cycle(ed, 4)
    return ph, [cine_stack(ph, n_slices=6), cine_lax(ph, "4ch")]


def test_cycle_objective_gradient_as_a_whole(cycle_views):
    """Frames' own objectives plus both couplings, checked together (the joint refinement's f)."""
    _, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=16, max_points=2000)
    objs = []
    rng = np.random.default_rng(3)
    for f in range(3):
        setup = fit_setup([v[f] for v in views], options)
        state = initial_state(setup)
        state.modes.phi = 0.5 * rng.normal(size=state.modes.phi.shape)  # away from the symmetric start
        objs.append(stage_problem(setup, 5, replace(JOINT_STAGE, max_points=1500), state).objective)
    joint = CycleObjective(objs, [TemporalSmoothnessTerm(0.05, periodic=True),
                                  CycleIncompressibilityTerm(objs[0].terms[0].F, 20.0)])
    x0 = joint.x0()
    assert joint.size == sum(o.size for o in objs) == x0.size
    rep = check_gradient(joint, x0, n_directions=4, full=False, rel_step=1e-6, taylor_rel_step=1e-3)
    rep.raise_if_failed()
    assert set(joint.coupling_values(x0)) == {"TemporalSmoothnessTerm", "CycleIncompressibilityTerm"}


@pytest.mark.slow
def test_joint_refinement_runs_and_reports(cycle_views):
    ph, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=25, max_points=6000)
    res = fit_cycle(views, options, periodic=True)
    rep = res.report()
    assert any(n.startswith("joint refinement: 4 frames together") for n in res.notes)
    for r in res.results:  # every frame's record ends with the joint stage
        last = r.stages[-1]
        assert last["name"] == "joint" and last["joint"] and last["frames"] == 4
        assert set(last["coupling"]) == {"TemporalSmoothnessTerm", "CycleIncompressibilityTerm"}
    cav = np.array([p.cavity_volume_ml for p in ph])
    fitted = np.array([f["cavity_ml"] for f in rep["frames"]])
    assert np.all(np.abs(fitted / cav - 1) < 0.06), fitted / cav - 1
    assert rep["myocardium_ml_range_pct"] < 2.0
    assert rep["es_frame"] == int(np.argmin(cav))


def test_shifts_are_shared_by_the_frames_of_a_slice(ed):
    """One set of breath-hold shifts for all frames: in ``x`` once, its gradient summed over frames."""
    ph = cardiac_cycle(ed, 4)
    views = [cine_stack(ph, n_slices=6, shift_mm=2.0, seed=1), cine_lax(ph, "4ch")]
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=9, max_points=2000)
    objs = []
    for f in range(3):
        setup = fit_setup([v[f] for v in views], options)
        assert setup.shift_model is not None
        state = initial_state(setup)
        objs.append(stage_problem(setup, 5, replace(JOINT_STAGE, max_points=1500), state).objective)
    joint = CycleObjective(objs, [TemporalSmoothnessTerm(0.05)], shared=("shifts",))
    assert joint.shared == ["shifts"]
    n_shift = objs[0].slices["shifts"].stop - objs[0].slices["shifts"].start
    assert n_shift > 0 and joint.size == sum(o.size for o in objs) - 2 * n_shift
    x = joint.x0() + 0.05 * np.random.default_rng(0).normal(size=joint.size)
    parts = joint.parts(x)
    for p, o in zip(parts[1:], objs[1:]):  # every frame sees the same shifts
        np.testing.assert_array_equal(p[o.slices["shifts"]], parts[0][objs[0].slices["shifts"]])
    check_gradient(joint, x, n_directions=4, full=False, rel_step=1e-6, taylor_rel_step=1e-3).raise_if_failed()
    # frames whose shifted slices differ cannot share: each keeps its own
    objs[1].shifts.index = objs[1].shifts.index[:-1]
    assert CycleObjective(objs, [], shared=("shifts",)).shared == []
