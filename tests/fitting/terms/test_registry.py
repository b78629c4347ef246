"""The registry of a stage's terms: which terms each stage gets, and a new term added by one entry."""

from dataclasses import dataclass

import numpy as np
import pytest

from meshrecon.fitting import FitOptions
from meshrecon.fitting.fit import fit_setup, initial_state, run_stages, stage_problem
from meshrecon.fitting.terms import registry
from meshrecon.io.volumes import read_labels
from meshrecon.lv.sample_data import sample_paths
from meshrecon.testing import check_gradient

from _terms import STAGE_FD


@pytest.fixture(scope="module")
def setup():
    paths = sample_paths()
    vols = [read_labels(paths["ed_sax"]), read_labels(paths["ed_lax_4ch"])]
    return fit_setup(vols, FitOptions(myo=2, cavity=1, rv=3, cavity_weight=0.5, myocardial_volume_ml=90.0,
                                      shifts="inplane", max_points=3000))


def _names(prob):
    return [type(t).__name__ for t in prob.objective.terms]


def test_each_stage_gets_the_terms_that_apply_in_the_registry_order(setup):
    state = initial_state(setup)
    pose = stage_problem(setup, 0, setup.options.stages[0], state)
    # the similarity's stage: no modes to regularise; the long-axis plane shows the base, so its rim is free
    assert _names(pose) == ["DataTerm", "ThicknessTerm", "BasePriorTerm"]
    modes = stage_problem(setup, 1, setup.options.stages[1], state)
    assert _names(modes) == ["DataTerm", "CavityDataTerm", "ThicknessTerm", "IncompressibilityTerm", "ModePriorTerm",
                             "AngleQualityTerm", "RimGuardTerm", "ShiftPriorTerm", "BasePriorTerm"]
    order = [e.__name__ for e in registry.STAGE_TERMS]
    assert order.index("data_terms") == 0 and order.index("rim_height_terms") == len(order) - 1


@dataclass(frozen=True)
class _PosePrior:
    """A toy term: ``weight * |x_pose|^2``, an L2 prior on the similarity's own parameters."""

    weight: float
    reads = ("pose",)

    def __call__(self, state):
        x = state["pose"]
        return self.weight * float(x @ x), {"pose": 2.0 * self.weight * x}


def _pose_prior_terms(ctx):
    return ([_PosePrior(0.01)], []) if ctx.pose is not None and ctx.pose.free else ([], [])


def test_a_new_term_joins_every_stage_it_applies_to_by_one_registry_entry(setup, monkeypatch):
    monkeypatch.setattr(registry, "STAGE_TERMS", registry.STAGE_TERMS + [_pose_prior_terms])
    state = initial_state(setup)
    prob = stage_problem(setup, 0, setup.options.stages[0], state)
    assert _names(prob)[-1] == "_PosePrior"  # the pose is free in the similarity's stage
    x = prob.objective.x0() + 0.05 * np.random.default_rng(0).standard_normal(prob.objective.size)
    check_gradient(prob.objective, x, name="with the pose prior", scale=1.0, **STAGE_FD).raise_if_failed()
    assert "_PosePrior" not in _names(stage_problem(setup, 1, setup.options.stages[1], state))  # pose held there
    stages = run_stages(setup, initial_state(setup), setup.options.stages[:1])
    assert stages[0]["n_evals"] > 1
