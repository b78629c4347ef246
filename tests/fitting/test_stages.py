"""One stage's problem: the assembled objective (and constraints) each stage hands the optimiser,
gradient-checked where the fit starts it and where the fit really is (every term active)."""

import numpy as np
import pytest

from meshrecon.fitting import FitOptions
from meshrecon.fitting.fit import fit_setup, initial_state, run_stages, stage_problem
from meshrecon.fitting.terms import RimHeightTerm
from meshrecon.io.volumes import read_labels
from meshrecon.lv.sample_data import sample_paths
from meshrecon.testing import check_gradient

from _terms import STAGE_FD


# "perturb": the start is moved by that many mm (random, seeded) before the check. At the exact
# initial pose with a long-axis slice, the phantom's 4-chamber plane contains the template's
# symmetry axis, and the signed distance of sample points on that axis ties between a whole
# ring of closest points (a kink of the data term, not a gradient error); a generic start
# avoids that measure-zero set, as the house style asks. With shifts, at the exact initial
# state the ghd-9 objective's derivative along the sixth test direction is 7.7e-6 (the data
# term and the narrow shift prior nearly cancel there), so its rounding (5e-11 absolute, like
# every other direction) reads as a relative error of 1.6e-6; the same move avoids that too.
# "seed" (default 0) seeds that move. The signed distance has kinks on the medial surface of the
# mesh (a point equidistant from two parts of it): with the incompressible case's start at the
# axis through the slices' wall centres, the Taylor steps of the pose stage (up to 1e-3) crossed
# one such point (one sample's occupancy kinks at 1.25e-5 along the test direction, with the
# logistic profile too; the directional errors stay at 1e-8; seed 10 crossed one in ghd-fine): a
# start whose steps cross none.
CASES = {
    "ghd+shifts": dict(inputs=["ed_sax"], options=dict(shifts="inplane"), perturb=0.05),
    "ghd+lax+mma": dict(inputs=["ed_sax", "ed_lax_4ch"], options=dict(optimizer="mma", cavity_volume_ml=(90.0, 130.0)),
                        perturb=0.05),
    "coord": dict(inputs=["ed_sax"], options=dict(model="coord", shifts="none"), perturb=0.0),
    "ghd+incompressible": dict(inputs=["ed_sax"], options=dict(myocardial_volume_ml=90.0, shifts="none"), perturb=0.05,
                               seed=1),
    "ghd+quadrature": dict(inputs=["ed_sax"], options=dict(occupancy="vertex", shifts="none"), perturb=0.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_every_stage_objective_handed_to_the_optimiser(case):
    """The assembled objective (and constraints) of every stage, at the initial pose of a real fit."""
    c = CASES[case]
    paths = sample_paths()
    vols = [read_labels(paths[n]) for n in c["inputs"]]
    options = FitOptions(myo=2, cavity=1, rv=3, **c["options"])
    setup = fit_setup(vols, options)
    state = initial_state(setup)
    for k, st in enumerate(options.stages):
        prob = stage_problem(setup, k, st, state)
        x0 = prob.objective.x0() + c["perturb"] * np.random.default_rng(k + c.get("seed", 0)).standard_normal(
            prob.objective.size)
        # x is about 1 mm a unit; steps of 1e-6 mm (smaller ones drown in the rounding of a value of ~0.5)
        rep = check_gradient(prob.objective, x0, name=f"{case}/{st.name}", scale=1.0, **STAGE_FD)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        for con in prob.constraints:
            check_gradient(con.fun, x0, name=f"{case}/{st.name}/{con.name}", scale=1.0, **STAGE_FD).raise_if_failed()
        if case == "ghd+shifts" and st.modes != 0:
            assert prob.objective.slices.get("shifts") is not None  # the shifts are unknowns of this stage
        if case == "ghd+incompressible":  # the wall-volume term is in every stage with modes
            assert any(type(t).__name__ == "IncompressibilityTerm" for t in prob.objective.terms) == (st.modes != 0)
        if case == "ghd+lax+mma":  # the long-axis plane shows the base: the rim's lift is free in every stage
            assert prob.objective.slices.get("base") is not None
        if case == "ghd+lax+mma" and st.modes != 0:
            assert {con.name for con in prob.constraints} >= {"min_thickness>=4mm"}


#: Priors whose value and gradient are exactly zero where a stage can start: the mode prior at
#: phi = 0 (the first stage with modes starts undeformed), the shift and base priors at their
#: centres (shifts start at the crossings' measurement, the rim at its start).
_AT_THEIR_CENTRE = {"ModePriorTerm", "ShiftPriorTerm", "BasePriorTerm"}
#: Hinges that are exactly zero in a fit that does not fold: the rim's guard (checked where it bites, on a
#: real frame that folds without it, in ``tests/fitting/terms/test_rim_guard.py``).
_AT_REST = {"RimGuardTerm"}


@pytest.mark.slow
@pytest.mark.parametrize("optimizer", ["lbfgs", "mma"])
def test_every_stage_where_the_fit_really_is(optimizer):
    """Each stage's objective (and constraints) at the state it starts from in a real fit, every term
    active: the earlier stages run first. The thickness bound (6.5 mm) and the cavity band (60-80
    ml) bite, the wall-volume hold is off target (80 ml), the cavity data term is on, the slices
    shift and the rim is free (a long-axis plane shows the base)."""
    paths = sample_paths()
    vols = [read_labels(paths["ed_sax"]), read_labels(paths["ed_lax_4ch"])]
    options = FitOptions(myo=2, cavity=1, rv=3, shifts="inplane", cavity_weight=0.5, cavity_volume_ml=(60.0, 80.0),
                         myocardial_volume_ml=80.0, thickness_mm=6.5, optimizer=optimizer)
    setup = fit_setup(vols, options)
    seen = {}

    def check(k, st, prob):
        obj = prob.objective
        x0 = obj.x0()
        if k == 0:
            # the exact initial pose is a kink: the long-axis plane holds the template's symmetry
            # axis, and its samples there have a ring of closest points (the distance to a circle
            # at its centre). Measured there: directional errors 2.4e-2 at steps of 1e-6, 3e-7 at
            # 1e-7, and a Taylor remainder linear in the step (slope 1.06), as at any kink. The
            # first stage is checked 0.05 mm off that set; every later stage exactly where it starts.
            x0 = x0 + 0.05 * np.random.default_rng(0).standard_normal(x0.size)
        fd = STAGE_FD
        rep = check_gradient(obj, x0, name=f"{optimizer}/{st.name}", scale=1.0, **fd)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        for con in prob.constraints:
            check_gradient(con.fun, x0, name=f"{optimizer}/{st.name}/{con.name}", scale=1.0, **fd).raise_if_failed()
        s = obj.state(x0)
        for term in obj.terms:
            v, cot = term(s)
            g = obj.gradient(x0, s, cot)
            name = type(term).__name__
            seen.setdefault(name, []).append(float(np.linalg.norm(g)))
            if not np.any(g) and name in _AT_REST:
                assert v == 0.0
            elif not np.any(g):
                assert name in _AT_THEIR_CENTRE and v == 0.0, f"{st.name}: {name} contributes nothing ({v})"
                assert k < 2, f"{st.name}: {name} still at its centre"
        names = {type(t).__name__ for t in obj.terms}
        if st.modes != 0:
            want = {"DataTerm", "CavityDataTerm", "IncompressibilityTerm", "ModePriorTerm", "AngleQualityTerm",
                    "RimGuardTerm", "ShiftPriorTerm", "BasePriorTerm"}
            # MMA holds the thickness and the cavity band by constraints once the start is feasible
            want |= {"ThicknessTerm", "CavityVolumeTerm"} if optimizer == "lbfgs" else set()
            assert want <= names, want - names
        if optimizer == "mma" and st.modes != 0:
            assert prob.constraints or {"ThicknessTerm", "CavityVolumeTerm"} <= names

    state = initial_state(setup)
    run_stages(setup, state, options.stages, before=check)
    # every term pulls somewhere in the fit (the rim's guard where the fit folds: test_rim_guard)
    assert all(max(v) > 0 for name, v in seen.items() if name not in _AT_REST), seen


def test_every_stage_of_a_stack_alone_whose_base_is_unseen():
    """The shipped 5-slice stack alone: its last slice holds the wall all round, so the base is unseen and
    the rim's height prior is a term of every stage; each stage checked where it starts."""
    setup = fit_setup([read_labels(sample_paths()["ed_sax"])], FitOptions(myo=2, cavity=1, rv=3))
    assert setup.base_plane is not None and setup.base_plane.unseen and setup.rim_prior is not None
    pulls = []

    def check(k, st, prob):
        obj = prob.objective
        x0 = obj.x0()
        if k == 0:
            x0 = x0 + 0.05 * np.random.default_rng(0).standard_normal(x0.size)  # off the start's kink (above)
        rep = check_gradient(obj, x0, name=f"unseen/{st.name}", scale=1.0, **STAGE_FD)
        rep.raise_if_failed()
        assert rep.max_rel_error <= 1e-6
        terms = [t for t in obj.terms if isinstance(t, RimHeightTerm)]
        assert len(terms) == 1, st.name  # the similarity's stage too: its scale no longer pulls the rim down
        s = obj.state(x0)
        pulls.append(float(np.linalg.norm(obj.gradient(x0, s, terms[0](s)[1]))))

    run_stages(setup, initial_state(setup), setup.options.stages, before=check)
    assert max(pulls) > 0  # the prior pulls once the modes have moved the rim
