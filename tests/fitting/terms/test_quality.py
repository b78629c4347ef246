"""Triangle quality: the corner-angle penalty and its stage term."""

import numpy as np
import pytest

import _meshes
from meshrecon.fitting.terms import AngleQualityTerm, angle_quality_penalty
from meshrecon.testing import check_gradient

from _terms import FUNCTION_FD, check_term


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_gradient_at_every_scale(deformed, scale):
    V, F = deformed
    # a narrow range, so that many corners of the deformed template are outside it
    check_gradient(lambda x: angle_quality_penalty(x, F, (55.0, 65.0), weight=3.0), V * scale, name="angle_quality",
                   **FUNCTION_FD).raise_if_failed()


def test_angle_quality_is_zero_on_good_triangles_and_pushes_bad_ones_back(template_small):
    t = template_small
    assert angle_quality_penalty(t.V, t.F, (20.0, 140.0)) == (0.0, pytest.approx(np.zeros_like(t.V)))
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 0.05, 0]])  # a needle: two ~6 degree corners, one ~168
    F = np.array([[0, 1, 2]])
    v, g = angle_quality_penalty(V, F)
    lo, hi = np.radians([35.0, 110.0])
    theta = np.array([np.arctan2(0.05, 0.5)] * 2 + [np.pi - 2 * np.arctan2(0.05, 0.5)])
    assert v == pytest.approx(2 * (lo - theta[0]) ** 2 + (theta[2] - hi) ** 2)
    assert g[2, 1] < 0  # raising the apex opens the needle: the value falls along -g
    v2, _ = angle_quality_penalty(V - 1e-3 * g, F)
    assert v2 < v


def test_the_stage_term(template_small):
    V = _meshes.deformed_template(template_small, amplitude=2.0)[0]
    term = AngleQualityTerm(template_small.F, 1.0)
    assert term({"V": V})[0] == angle_quality_penalty(V, template_small.F)[0]
    check_term(term, {"V": V}, "angle_quality_term")
