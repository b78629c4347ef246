"""The joint refinement of a cycle: it runs and reports, picks the volume band or the penalty, and
its objective is the one the refinement builds, gradient-checked."""

from dataclasses import replace

import numpy as np
import pytest

from meshrecon.cycle import fit_cycle
from meshrecon.cycle.fit import JOINT_STAGE
from meshrecon.fitting import FitOptions
from meshrecon.fitting.fit import fit_setup, initial_state
from meshrecon.lv.phantoms import cardiac_cycle, cine_lax, cine_stack
from meshrecon.testing import check_gradient
from meshrecon.outputs.cycle import cycle_report


@pytest.fixture(scope="module")
def cycle_views(ed):
    ph = cardiac_cycle(ed, 4)
    return ph, [cine_stack(ph, n_slices=6), cine_lax(ph, "4ch")]


@pytest.mark.slow
def test_joint_refinement_runs_and_reports(cycle_views):
    ph, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=25, max_points=6000)
    res = fit_cycle(views, options, periodic=True)
    rep = cycle_report(res)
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


def test_joint_refinement_picks_the_band_or_falls_back_to_the_penalty(cycle_views, monkeypatch):
    from meshrecon.cycle import fit as cycle_fit

    monkeypatch.setattr(cycle_fit, "JOINT_STAGE", replace(JOINT_STAGE, maxeval=6))
    _, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=9, max_points=1500, shifts="none")

    def fits():
        out = []
        for f in range(3):
            setup = fit_setup([v[f] for v in views], options)
            out.append([setup, initial_state(setup), [], 0.0])
        return out

    wide = cycle_fit.refine_jointly(fits(), options, True, False, 1e-3, band_pct=40.0)
    assert "within +-40 % of the cycle's mean (MMA)" in wide
    narrow = cycle_fit.refine_jointly(fits(), options, True, False, 1e-3, band_pct=1e-6)
    assert "outside the +-1e-06 % volume band, so the penalty holds it instead" in narrow
    assert "held to the cycle's mean (weight 20)" in narrow


@pytest.mark.slow
def test_the_joint_objective_as_the_refinement_builds_it(cycle_views):
    """The joint refinement's objective exactly where it starts (after the frame-by-frame fits):
    every frame's own terms, the slice shifts shared by all frames, temporal smoothness and the
    cycle's incompressibility; then the volume band's MMA constraints at the same point."""
    from meshrecon.cycle.fit import fit_frames
    from meshrecon.cycle.refine import JOINT_SMOOTHNESS, joint_problem

    _, views = cycle_views
    options = FitOptions(myo=2, cavity=1, rv=3, faces=800, modes=16, shifts="inplane")
    fits, _ = fit_frames(views, options, [0, 1, 2])
    jp = joint_problem(fits, options, incompressibility=True, periodic=False, smoothness_weight=JOINT_SMOOTHNESS)
    joint = jp.objective
    assert list(joint.shared) == ["shifts"] and not jp.constraints
    assert [type(c).__name__ for c in joint.couplings] == ["TemporalSmoothnessTerm", "CycleIncompressibilityTerm"]
    assert all(p.shifts is not None and p.shifts.block.free for p in jp.problems)
    x0 = joint.x0()
    per_frame = sum(o.size for o in joint.objectives)
    assert x0.size < per_frame  # the shifts are one block for the cycle, not one per frame
    rep = check_gradient(joint, x0, name="joint", scale=1.0, n_directions=6, full=False, rel_step=1e-6,
                         taylor_rel_step=1e-3)
    rep.raise_if_failed()
    values = joint.coupling_values(x0)
    assert all(v > 0 for v in values.values()), values  # both couplings pull at the start
    band = joint_problem(fits, options, incompressibility=True, periodic=False, smoothness_weight=JOINT_SMOOTHNESS,
                         band_pct=5.0)
    assert len(band.constraints) == 2 * len(fits)
    for con in band.constraints:
        check_gradient(con.fun, band.objective.x0(), name=con.name, scale=1.0, n_directions=4, full=False,
                       rel_step=1e-6, taylor_rel_step=1e-3).raise_if_failed()
