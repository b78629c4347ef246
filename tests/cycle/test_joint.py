"""The joint terms of a cycle: temporal smoothness, incompressibility, the volume band, shared shifts, the
coupled objective's gradient."""

from dataclasses import replace

import numpy as np
import pytest

import _meshes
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


def _of_vertices(term):
    """A coupling term as a function of the frames' vertices: ``value, (T, n, 3) cotangent``."""
    def f(Vs):
        v, cot = term({"Vs": Vs})
        return v, cot["Vs"]

    return f


@pytest.mark.parametrize("periodic", [False, True])
@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_temporal_smoothness_gradient(periodic, scale):
    Vs, _ = _trajectories()
    term = TemporalSmoothnessTerm(1e-2, periodic)
    check_gradient(_of_vertices(term), Vs * scale, name="smoothness").raise_if_failed()


def test_temporal_smoothness_costs_a_motion_the_same_at_any_frame_count():
    # a discretised integral of |acceleration|^2: refining the sampling of one smooth motion
    # leaves the penalty (nearly) unchanged; the plain sum of squares would fall like 1/T^3
    V, _ = _meshes.bumpy_sphere(level=1, seed=0, amplitude=0.05)

    def cost(T):
        Vs = np.stack([V * (1.0 + 0.2 * np.sin(2 * np.pi * k / T)) for k in range(T)])
        return TemporalSmoothnessTerm(1.0, periodic=True)({"Vs": Vs})[0]

    assert cost(50) == pytest.approx(cost(REFERENCE_FRAMES), rel=0.02)
    assert cost(100) == pytest.approx(cost(REFERENCE_FRAMES), rel=0.02)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_cycle_incompressibility_gradient(scale):
    Vs, F = _trajectories()
    term = CycleIncompressibilityTerm(F, 20.0)
    check_gradient(_of_vertices(term), Vs * scale, name="cycle incompressibility").raise_if_failed()
    same = np.stack([Vs[0]] * 4)  # equal volumes: no penalty, no gradient
    v, g = _of_vertices(term)(same)
    assert v == 0.0 and np.abs(g).max() < 1e-12
    vols = np.array([enclosed_volume(V, F) for V in Vs])
    assert term({"Vs": Vs})[0] == pytest.approx(20.0 * np.sum((vols / vols.mean() - 1) ** 2))


@pytest.fixture(scope="module")
def cycle_views(ed):
    ph = cardiac_cycle(ed, 4)
    return ph, [cine_stack(ph, n_slices=6), cine_lax(ph, "4ch")]


def test_cycle_objective_gradient_as_a_whole(cycle_views):
    """Frames' own objectives plus both couplings, checked together (the joint refinement's f)."""
    _, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=16, max_points=2000)
    objs = []
    # seed 3 (the circle-centre shift pre-step moved the start) put a kink of the signed distance (a
    # closest-feature switch) within a step of x0 along one direction: its error grew with the step
    # (4.9e-6 at 3x, 1.2e-6 at 1x, within rtol at 1/3 and 1/10), the other three 1e-8 to 1e-10
    rng = np.random.default_rng(4)
    for f in range(3):
        setup = fit_setup([v[f] for v in views], options)
        state = initial_state(setup)
        state["modes"].phi = 0.5 * rng.normal(size=state["modes"].phi.shape)  # away from the symmetric start
        objs.append(stage_problem(setup, 5, replace(JOINT_STAGE, max_points=1500), state).objective)
    joint = CycleObjective(objs, [TemporalSmoothnessTerm(0.05, periodic=True),
                                  CycleIncompressibilityTerm(objs[0].terms[0].F, 20.0)])
    x0 = joint.x0()
    assert joint.size == sum(o.size for o in objs) == x0.size
    rep = check_gradient(joint, x0, n_directions=4, full=False, rel_step=1e-6, taylor_rel_step=1e-3)
    rep.raise_if_failed()
    assert set(joint.coupling_values(x0)) == {"TemporalSmoothnessTerm", "CycleIncompressibilityTerm"}


def _shift_objectives(views, frames):
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=9, max_points=2000)
    objs = []
    for f in frames:
        setup = fit_setup([v[f] for v in views], options)
        assert setup.shift_model is not None
        objs.append(stage_problem(setup, 5, replace(JOINT_STAGE, max_points=1500), initial_state(setup)).objective)
    return objs


def test_shifts_are_shared_by_the_frames_of_a_slice(ed):
    """One set of breath-hold shifts for all frames: in ``x`` once, its gradient summed over frames."""
    ph = cardiac_cycle(ed, 4)
    views = [cine_stack(ph, n_slices=6, shift_mm=2.0, seed=1), cine_lax(ph, "4ch")]
    objs = _shift_objectives(views, range(3))
    joint = CycleObjective(objs, [TemporalSmoothnessTerm(0.05)], shared=("shifts",))
    assert joint.shared == ["shifts"]
    n_shift = objs[0].slices["shifts"].stop - objs[0].slices["shifts"].start
    assert n_shift > 0 and joint.size == sum(o.size for o in objs) - 2 * n_shift
    x = joint.x0() + 0.05 * np.random.default_rng(0).normal(size=joint.size)
    parts = joint.parts(x)
    for p, o in zip(parts[1:], objs[1:]):  # every frame sees the same shifts
        np.testing.assert_array_equal(p[o.slices["shifts"]], parts[0][objs[0].slices["shifts"]])
    check_gradient(joint, x, n_directions=4, full=False, rel_step=1e-6, taylor_rel_step=1e-3).raise_if_failed()


def test_shifts_are_shared_slice_by_slice_when_a_slice_empties(ed):
    # at end-systole the base descends out of a basal slice: that frame has one shifted slice fewer;
    # with long-axis references (no gauge projection) the frames still share every slice's shift
    ph = cardiac_cycle(ed, 25)
    sax = cine_stack(ph, n_slices=10, slice_spacing=10.0, shift_mm=2.0, seed=3)
    objs = _shift_objectives([sax, cine_lax(ph, "4ch")], [0, 9])
    sizes = [o.shifts.index.size for o in objs]
    assert sizes[0] == sizes[1] + 1
    joint = CycleObjective(objs, [], shared=("shifts",))
    assert joint.shared == ["shifts"] and joint._shared["shifts"].stop - joint._shared["shifts"].start == 2 * sizes[0]
    x = joint.x0() + 0.05 * np.random.default_rng(1).normal(size=joint.size)
    p0, p9 = joint.parts(x)
    s0 = p0[objs[0].slices["shifts"]].reshape(-1, 2)
    s9 = p9[objs[1].slices["shifts"]].reshape(-1, 2)
    common = np.isin(objs[0].shifts.index, objs[1].shifts.index)
    np.testing.assert_array_equal(s0[common], s9)  # the same shift for a slice in both frames
    check_gradient(joint, x, n_directions=3, full=False, rel_step=1e-6, taylor_rel_step=1e-3).raise_if_failed()
    # without long-axis slices each frame's gauge projects over its own slices: not shareable
    alone = _shift_objectives([sax], [0, 9])
    assert CycleObjective(alone, [], shared=("shifts",)).shared == []


def _small_joint(cycle_views, n_frames=3, couplings=()):
    _, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=16, max_points=2000)
    objs, rng = [], np.random.default_rng(3)
    for f in range(n_frames):
        setup = fit_setup([v[f] for v in views], options)
        state = initial_state(setup)
        state["modes"].phi = 0.5 * rng.normal(size=state["modes"].phi.shape)
        objs.append(stage_problem(setup, 5, replace(JOINT_STAGE, max_points=1500), state).objective)
    return CycleObjective(objs, list(couplings)), objs[0].terms[0].F


def test_volume_band_constraints_and_their_gradients(cycle_views):
    from meshrecon.cycle.joint import CycleVolumeBand

    joint, F = _small_joint(cycle_views)
    band = CycleVolumeBand(joint, F, 0.01)
    cons = band.constraints()
    assert len(cons) == 6 and cons[0].name == "volume_frame0_high"
    x = joint.x0()
    vols = np.array([enclosed_volume(o.state(p)["V"], F) for o, p in zip(joint.objectives, joint.parts(x))])
    r, _ = band.ratio(x, 1)
    assert r == pytest.approx(vols[1] / vols.mean(), rel=1e-12)
    assert cons[2].fun(x)[0] == pytest.approx(r - 1 - 0.01) and cons[3].fun(x)[0] == pytest.approx(1 - r - 0.01)
    for t in range(3):
        check_gradient(lambda z, t=t: band.ratio(z, t), x, n_directions=3, full=False, rel_step=1e-6,
                       taylor_rel_step=1e-3).raise_if_failed()


def test_mma_keeps_every_frame_in_the_volume_band(cycle_views):
    from meshrecon.cycle.joint import CycleVolumeBand
    from meshrecon.fitting.optimize import minimize

    joint, F = _small_joint(cycle_views, couplings=[TemporalSmoothnessTerm(0.05)])
    x0 = joint.x0()
    probe = CycleVolumeBand(joint, F, 0.0)
    spread = max(abs(probe.ratio(x0, t)[0] - 1) for t in range(3))
    band = CycleVolumeBand(joint, F, spread + 0.002)  # a band just around the start's volumes
    assert all(c.fun(x0)[0] <= 0 for c in band.constraints())
    res = minimize(joint, x0, method="mma", maxeval=12, constraints=band.constraints())
    assert res.fun < joint(x0)[0]
    assert all(v <= 1e-6 for v in res.constraint_values.values()), res.constraint_values


