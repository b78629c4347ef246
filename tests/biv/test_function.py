"""RV function: volumes, ejection fraction and free-wall strain of meshes with known answers."""

import numpy as np
import pytest

from meshrecon.biv.function import free_wall_line, rv_function
from meshrecon.biv.template import REGION_RV_FREE, rv_template


@pytest.fixture(scope="module")
def rv():
    return rv_template(1000)


def test_free_wall_line_lies_on_the_free_wall_in_its_plane(rv):
    line = free_wall_line(rv)
    P = line.points(rv.V)
    np.testing.assert_allclose(P[:, 1], 0.0, atol=1e-9)
    assert np.all(rv.vertex_regions[line.edges] == REGION_RV_FREE)
    steps = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert steps.max() < 4 * np.median(steps)  # in order along the wall: no jumps across the cavity
    assert line.length(rv.V) > 50.0


def test_rv_function_of_scaled_cavities(rv):
    """Scaling the ED cavity by 0.8 shrinks its volume by 0.8^3 and every length by 0.8: RVEF 48.8 %, GLS -20 %."""
    V, F = rv.V, rv.F
    c = V.mean(axis=0)
    meshes = [(V, F), (c + 0.9 * (V - c), F), (c + 0.8 * (V - c), F)]
    out = rv_function(meshes, rv)
    assert out["rv_ed"] == 0 and out["rv_es"] == 2
    assert out["rvef_pct"] == pytest.approx(100 * (1 - 0.8**3), rel=1e-9)
    assert out["rvsv_ml"] == pytest.approx(out["rvedv_ml"] * (1 - 0.8**3), rel=1e-9)
    assert out["rv_gls_pct"] == pytest.approx(-20.0, rel=1e-9)
    np.testing.assert_allclose(out["rv_gls_curve_pct"], [0.0, -10.0, -20.0], atol=1e-9)


def test_an_inside_out_rv_is_refused(rv):
    with pytest.raises(ValueError, match="inside out"):
        rv_function([(rv.V, rv.F[:, ::-1])], rv)
