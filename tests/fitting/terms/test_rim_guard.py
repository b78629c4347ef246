"""The basal rim's guard: its pairs, its penalty and gradient, its stage term, and a real frame it keeps from folding."""

from dataclasses import replace

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.fit import fit_setup, initial_state, run_stages, stage_problem, state_vertices
from meshrecon.fitting.base_rim import template_axes
from meshrecon.fitting.terms import GUARD_MARGIN_MM, RimGuardTerm, rim_guard_penalty, rim_guard_precompute
from meshrecon.geometry.intersections import self_intersecting_pairs
from meshrecon.io.volumes import read_labels
from meshrecon.lv.regions import REGION_BASE, REGION_ENDO
from meshrecon.lv.template import lv_template
from meshrecon.testing import check_gradient

from _real import REAL
from _terms import FUNCTION_FD, STAGE_FD, check_term


def _folded(template, rise_mm=8.0, seed=0):
    """The template with its guarded vertices lifted through the rim, and a little noise."""
    pre = rim_guard_precompute(template)
    _, _, _, ez = template_axes(template)
    V = template.V.copy()
    V[np.unique(pre.vertices)] += rise_mm * ez
    V += 0.3 * np.random.default_rng(seed).normal(size=V.shape)
    return V, pre


@pytest.mark.parametrize("faces", [1000, 2000, 4000])
def test_every_guarded_vertex_is_endocardial_below_the_rim_and_paired_at_its_angle(faces):
    t = lv_template(faces)
    pre = rim_guard_precompute(t)
    assert np.all(t.vertex_regions[pre.vertices] == REGION_ENDO)
    assert np.all(t.face_regions[pre.faces] == REGION_BASE)
    c, ex, ey, ez = template_axes(t)
    z = (t.V - c) @ ez
    assert np.all((z[pre.vertices] < -1.0) & (z[pre.vertices] > -11.0))
    # every guarded vertex has rim faces on both sides of its angle
    angle = lambda X: np.arctan2((X - c) @ ey, (X - c) @ ex)
    d = np.angle(np.exp(1j * (angle(t.V[t.F[pre.faces]].mean(axis=1)) - angle(t.V[pre.vertices]))))
    for v in np.unique(pre.vertices):
        m = pre.vertices == v
        assert d[m].min() < 0 < d[m].max()


def test_the_template_costs_nothing_and_a_template_without_regions_has_no_guard():
    t = lv_template(2000)
    value, grad = rim_guard_penalty(t.V, t.F, rim_guard_precompute(t))
    assert value == 0.0 and not grad.any()
    assert rim_guard_precompute(replace(t, face_regions=None, vertex_regions=None)) is None


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_gradient_of_a_folded_rim_at_every_scale(scale):
    t = lv_template(2000)
    V, pre = _folded(t)
    assert rim_guard_penalty(V, t.F, pre)[0] > 0
    check_gradient(lambda x: rim_guard_penalty(x, t.F, pre, margin_mm=GUARD_MARGIN_MM * scale, weight=0.3), V * scale,
                   name="rim_guard", **FUNCTION_FD).raise_if_failed()


def test_the_penalty_pushes_a_lifted_vertex_back_below_the_rim():
    t = lv_template(2000)
    V, pre = _folded(t)
    value, grad = rim_guard_penalty(V, t.F, pre)
    _, _, _, ez = template_axes(t)
    up = grad[np.unique(pre.vertices)] @ ez
    # descending -grad lowers them: the ring below the circle (28 vertices), now above the rim, and none raised
    assert np.sum(up > 0) >= 28 and np.all(up > -1e-3 * np.abs(up).max())
    assert rim_guard_penalty(V - 1e-2 * grad, t.F, pre)[0] < value


def test_the_stage_term():
    t = lv_template(2000)
    V, pre = _folded(t, rise_mm=6.0)
    term = RimGuardTerm(t.F, pre, 0.02)
    assert term({"V": V})[0] == rim_guard_penalty(V, t.F, pre, weight=0.02)[0] > 0
    check_term(term, {"V": V}, "rim_guard_term")


def test_the_weight_is_checked():
    with pytest.raises(ValueError, match="rim_guard_weight"):
        FitOptions(myo=2, rim_guard_weight=-1.0)


@pytest.mark.slow
def test_a_real_frame_that_folded_is_fitted_without_self_intersections():
    """Frame 1 of the real patient's cine (6 SAX + 5 LAX planes), fitted alone: without the guard the basal rim's
    faces cut the endocardium below them (3 face pairs); with it, none. Where the unguarded fit ends, the last
    stage's assembled objective with the guard (biting there) passes its gradient check."""
    vols = [read_labels(REAL / "bivme_patient1" / "F01_sax6_lax5" / f"input{i}.nii.gz") for i in range(6)]
    guarded = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3))
    assert len(self_intersecting_pairs(guarded.V, guarded.F)) == 0
    setup = fit_setup(vols, FitOptions(myo=2, cavity=1, rv=3, rim_guard_weight=0.0))
    state = initial_state(setup)
    run_stages(setup, state, setup.options.stages)
    assert len(self_intersecting_pairs(state_vertices(setup, state), setup.template.F)) > 0
    with_guard = replace(setup, options=replace(setup.options, rim_guard_weight=0.01))
    k = len(setup.options.stages) - 1
    prob = stage_problem(with_guard, k, setup.options.stages[k], state)
    obj = prob.objective
    x0 = obj.x0()
    guard = next(t for t in obj.terms if isinstance(t, RimGuardTerm))
    assert guard(obj.state(x0))[0] > 0
    rep = check_gradient(obj, x0, name="folded/ghd-fine", scale=1.0, **STAGE_FD)
    rep.raise_if_failed()
    assert rep.max_rel_error <= 1e-6
