"""Wall thickness: the smooth thickness, the penalty and the MMA constraint on its minimum, the stage term."""

import numpy as np
import pytest

from meshrecon.fitting.terms import (MinThicknessConstraint, ThicknessTerm, min_thickness_constraint, thickness_penalty,
                                     thickness_precompute, wall_thickness)
from meshrecon.testing import check_gradient

from _terms import FUNCTION_FD, check_term


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_penalty_and_constraint_gradients_at_every_scale(deformed, template_small, scale):
    V, _ = deformed
    pre = thickness_precompute(template_small)
    check_gradient(lambda x: thickness_penalty(x, pre, min_mm=7.0 * scale, softness_mm=0.5 * scale), V * scale,
                   name="thickness_penalty", **FUNCTION_FD).raise_if_failed()
    check_gradient(lambda x: min_thickness_constraint(x, pre, 4.0 * scale, 0.25 * scale), V * scale,
                   name="min_thickness", **FUNCTION_FD).raise_if_failed()


def test_bad_inputs_are_refused(template_small):
    from meshrecon.lv.template import Template

    bare = Template(V=template_small.V, F=template_small.F)
    with pytest.raises(ValueError, match="regions"):
        thickness_precompute(bare)
    with pytest.raises(ValueError, match="min_mm"):
        thickness_penalty(template_small.V, thickness_precompute(template_small), min_mm=-1.0)


def test_thickness_of_the_template_matches_its_shape(template_2000):
    t = template_2000
    th, _ = wall_thickness(t.V, thickness_precompute(t))
    assert th.min() > 4.0 and th.max() < 9.0
    sh = t.shape
    # at the equator the wall is epi_radius - endo_radius thick
    eq = np.abs(t.V[thickness_precompute(t).query, 2] + sh.base_height) < 2.0
    assert np.median(th[eq]) == pytest.approx(sh.epi_radius - sh.endo_radius, abs=0.3)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_wall_thickness_vjp_at_the_undeformed_template(template_small, scale):
    """The soft-minimum thickness is differentiable where fits start (ties between faces included)."""
    from meshrecon.testing import check_vjp

    pre = thickness_precompute(template_small)
    V = template_small.V * scale
    rep = check_vjp(lambda x: wall_thickness(x, pre, 0.1 * scale)[0], lambda x, w: wall_thickness(x, pre, 0.1 * scale)[1](w),
                    V, name="wall_thickness", **FUNCTION_FD)
    rep.raise_if_failed()
    rep = check_gradient(lambda x: thickness_penalty(x, pre, min_mm=7.0 * scale, softness_mm=0.5 * scale,
                                                     temperature_mm=0.1 * scale), V, name="penalty@template", **FUNCTION_FD)
    rep.raise_if_failed()
    assert np.median(rep.taylor_slopes) > 1.9


@pytest.mark.parametrize("min_mm", [2.0, 6.0, 7.0, 12.0])
def test_thickness_penalty_skips_exactly_the_vertices_that_cannot_count(deformed, template_small, min_mm):
    from meshrecon.fitting.terms.thickness import _smooth_hinge

    V, _ = deformed
    pre = thickness_precompute(template_small)
    t, vjp = wall_thickness(V, pre)  # every vertex through the soft minimum
    h, dh = _smooth_hinge((min_mm - t) / 0.5)
    value, grad = thickness_penalty(V, pre, min_mm=min_mm, softness_mm=0.5)
    assert value == pytest.approx(0.5 * h.sum() / t.size, rel=1e-12, abs=1e-300)
    np.testing.assert_allclose(grad, vjp(-dh / t.size), rtol=1e-12, atol=1e-15)
    if min_mm == 2.0:  # a wall of 4-9 mm: nothing below 2.5 mm, the term is exactly zero
        assert value == 0.0 and not grad.any()


def test_smooth_hinge_has_a_continuous_slope():
    from meshrecon.fitting.terms.thickness import _smooth_hinge

    z = np.array([-1.0 - 1e-9, -1.0 + 1e-9, 1.0 - 1e-9, 1.0 + 1e-9, -3.0, 0.0, 3.0])
    h, dh = _smooth_hinge(z)
    np.testing.assert_allclose(h[:4], [0.0, 0.0, 1.0, 1.0], atol=1e-8)
    np.testing.assert_allclose(dh[:4], [0.0, 0.0, 1.0, 1.0], atol=1e-8)
    np.testing.assert_allclose(h[4:], [0.0, 0.25, 3.0]) and np.testing.assert_allclose(dh[4:], [0.0, 0.5, 1.0])


def test_soft_thickness_stays_a_thickness_in_mm(template_2000):
    """Between the closest-face distance and that plus a few temperatures."""
    from meshrecon.dvs.closest import closest_points

    t = template_2000
    pre = thickness_precompute(t)
    hard = closest_points(t.V[pre.query], t.V, pre.faces).distance
    soft, _ = wall_thickness(t.V, pre)
    assert np.all(soft >= hard - 1e-9) and np.all(soft <= hard + 3 * 0.1)


def test_thickness_term_is_smooth_at_the_template_and_its_similarity_copies(pre, template_small):
    from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix

    term = ThicknessTerm(pre, min_mm=7.0, weight=1.0)  # 7 mm: most of the wall is in the penalty's band
    R = rotation_matrix(quaternion_from_axis_angle([0.2, 1.0, -0.4], 1.1))
    copies = {"template": template_small.V, "scaled": 1.1 * template_small.V,
              "rotated+shifted": template_small.V @ R.T + [30.0, -12.0, 4.0]}
    for name, V in copies.items():
        rep = check_term(term, {"V": V}, f"thickness/{name}")
        assert rep.max_rel_error < 1e-6 and np.median(rep.taylor_slopes) > 1.9, (name, rep)


def test_thickness_term_skips_its_search_only_when_the_bound_says_zero(pre, template_small, rng):
    from meshrecon.fitting.terms import THICKNESS_SOFTNESS_MM

    V = template_small.V
    term = ThicknessTerm(pre, 4.0, 0.05)  # the small template's wall: 4-9 mm
    fresh = lambda X, t=4.0: ThicknessTerm(pre, t, 0.05)({"V": X})  # noqa: E731
    for X in (V, V + 0.05 * rng.standard_normal(V.shape), V * 0.6, V + 0.05 * rng.standard_normal(V.shape)):
        v, c = term({"V": X})
        v1, c1 = fresh(X)
        assert v == v1 and np.array_equal(c["V"], c1["V"])
    assert term({"V": V * 0.6})[0] > 0  # a wall thinned below 4 mm: searched, not skipped
    thin = ThicknessTerm(pre, 8.0 - THICKNESS_SOFTNESS_MM, 0.05)
    assert thin({"V": V})[0] > 0 and thin._ref["d_min"] < 8.0


def test_the_minimum_constraint_holds_on_the_template_and_is_differentiable(pre, template_small):
    c = MinThicknessConstraint(pre, 4.0)
    v, _ = c({"V": template_small.V})
    assert v < 0 and c.name == "min_thickness>=4mm"  # the template's wall is thicker than 4 mm
    check_term(c, {"V": template_small.V}, c.name)
