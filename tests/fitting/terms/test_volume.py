"""Volumes: the wall's (incompressibility) and the cavity's (bounds, as a penalty and as constraints)."""

import pytest

from meshrecon.fitting.terms import (CavityBoundConstraint, CavityVolumeTerm, IncompressibilityTerm, cavity_volume,
                                     volume_term)
from meshrecon.geometry import enclosed_volume
from meshrecon.lv.cavity import cavity_mesh
from meshrecon.testing import check_gradient

from _terms import FUNCTION_FD, check_term


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_volume_gradients_at_every_scale(deformed, template_small, scale):
    V, F = deformed
    check_gradient(lambda x: volume_term(x, F, 120.0 * scale**3), V * scale, name="volume", **FUNCTION_FD).raise_if_failed()
    check_gradient(lambda x: cavity_volume(x, template_small), V * scale, name="cavity_volume", **FUNCTION_FD).raise_if_failed()


def test_the_wall_volume_term_is_zero_on_target_and_refuses_a_zero_target(template_small):
    t = template_small
    v = enclosed_volume(t.V, t.F) / 1000.0
    assert volume_term(t.V, t.F, v)[0] == pytest.approx(0.0, abs=1e-20)
    assert volume_term(t.V, t.F, 2 * v, weight=3.0)[0] == pytest.approx(3.0 * 0.25)  # half the target: 3 (1/2)^2
    with pytest.raises(ValueError, match="target_ml"):
        volume_term(t.V, t.F, 0.0)


def test_the_incompressibility_term_off_target(pre, deformed):
    term = IncompressibilityTerm(pre, 80.0, 20.0)
    v, _ = term({"V": deformed[0]})
    assert v > 0
    check_term(term, {"V": deformed[0]}, "incompressibility")


def test_cavity_volume_matches_the_cavity_mesh(template_2000):
    t = template_2000
    vol, _ = cavity_volume(t.V, t)
    Vc, Fc = cavity_mesh(t)
    assert vol == pytest.approx(enclosed_volume(Vc, Fc))
    assert vol / 1000 == pytest.approx(t.shape.cavity_volume_ml, rel=0.02)  # inscribed polyhedron


def test_cavity_volume_term_inside_below_and_above_the_band(pre, template_small):
    vol = template_small.shape.cavity_volume_ml
    for bounds, zero in (((0.5 * vol, 2 * vol), True), ((1.2 * vol, 2 * vol), False), ((0.2 * vol, 0.8 * vol), False)):
        term = CavityVolumeTerm(pre, bounds, 1.0)
        v, _ = term({"V": template_small.V})
        assert (v == 0.0) == zero
        if not zero:
            check_term(term, {"V": template_small.V}, f"cavity_band{bounds}")


def test_the_cavity_bounds_as_constraints(pre, template_small):
    vol = template_small.shape.cavity_volume_ml
    for c in (CavityBoundConstraint(pre, 0.9 * vol, -1.0), CavityBoundConstraint(pre, 1.1 * vol, 1.0)):
        v, _ = c({"V": template_small.V})
        assert v < 0, c.name  # the template's cavity is inside +-10 %
        check_term(c, {"V": template_small.V}, c.name)
    assert CavityBoundConstraint(pre, 2.0 * vol, -1.0)({"V": template_small.V})[0] == pytest.approx(0.5, rel=0.03)
