"""Priors on the modes, the slice shifts, the basal rim, and the unseen base's rim height."""

import numpy as np
import pytest

import _meshes
from meshrecon.fitting.terms import BasePriorTerm, ModePriorTerm, RimHeightTerm, ShiftPriorTerm, plane_height_penalty
from meshrecon.testing import check_gradient

from _terms import FUNCTION_FD, check_term


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_plane_height_gradient_at_every_scale(deformed, scale):
    V, _ = deformed
    # the rim's mean height above a tilted plane, off its centre (the prior of an unseen base)
    check_gradient(lambda x: plane_height_penalty(x, np.arange(0, len(x), 7), scale * np.array([1.0, -2.0, 3.0]),
                                                  np.array([0.2, -0.1, 1.0]), 4.0 * scale, weight=0.3),
                   V * scale, name="plane_height", **FUNCTION_FD).raise_if_failed()


def test_plane_height_is_the_mean_height_of_the_chosen_vertices():
    V = np.array([[0.0, 0, 1], [5, 0, 3], [0, 5, 20]])
    v, g = plane_height_penalty(V, [0, 1], np.zeros(3), np.array([0.0, 0.0, 2.0]), sigma_mm=2.0, weight=0.5)
    assert v == pytest.approx(0.5 * 2.0**2 / 2.0**2)  # h = (1 + 3) / 2 = 2 mm above z = 0
    assert np.allclose(g[:2], [[0, 0, 0.25], [0, 0, 0.25]]) and not g[2].any()  # 2 w h / sigma^2 / 2 along n
    with pytest.raises(ValueError, match="sigma_mm"):
        plane_height_penalty(V, [0], np.zeros(3), np.array([0.0, 0, 1]), sigma_mm=0.0)


def test_priors_on_the_blocks_own_parameters(template_small, rng):
    check_term(ModePriorTerm(0.3), {"modes": rng.standard_normal(48)}, "mode_prior", key="modes")
    v, cot = ModePriorTerm(0.3)({"modes": np.r_[np.ones(3), np.zeros(45)]})
    assert v == 0.0 and not cot["modes"].any()  # the constant mode carries no prior
    check_term(ShiftPriorTerm(3.0, 0.01), {"shifts": rng.standard_normal(10)}, "shift_prior", key="shifts")
    assert ShiftPriorTerm(3.0, 1.0)({"shifts": np.array([3.0, 0.0])})[0] == pytest.approx(1.0)  # one sigma: weight
    # about a measured centre, a width per entry (the plane crossings' slices)
    centre, sig = rng.standard_normal(10), 0.5 + rng.random(10)
    check_term(ShiftPriorTerm(sig, 0.01, centre), {"shifts": rng.standard_normal(10)}, "shift_prior_centred", key="shifts")
    assert ShiftPriorTerm(np.array([0.5, 2.0]), 1.0, np.array([1.0, 1.0]))(
        {"shifts": np.array([1.5, 3.0])})[0] == pytest.approx(2.0)  # one sigma each
    check_term(BasePriorTerm(np.array([1.0, -2.0, 0.5]), 10.0, 0.01), {"base": rng.standard_normal(3)}, "base_prior",
                key="base")
    assert BasePriorTerm(np.zeros(3), 10.0, 0.01)({"base": np.array([0.0, 10.0, 0.0])})[0] == pytest.approx(0.01)
    rim = RimHeightTerm(np.arange(0, len(template_small.V), 5), np.array([0.0, 0.0, -3.0]), np.array([0.1, 0.0, 1.0]),
                        4.6, 0.01)
    check_term(rim, {"V": _meshes.deformed_template(template_small)[0]}, "rim_height")
