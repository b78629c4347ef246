"""The quadratures: their VJPs at every scale, agreement with the winding number, its zero gradient."""

import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import FaceQuadrature, VertexQuadrature, WindingNumber
from meshrecon.testing import check_vjp


@pytest.fixture(scope="module", params=["template", "deformed"])
def mesh(request, template_small):
    if request.param == "template":
        return template_small.V, template_small.F
    return _meshes.deformed_template(template_small)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_quadrature_vjp_at_scales(scale):
    V, F = _meshes.bumpy_sphere(level=2, seed=4, amplitude=0.05)
    P = scale * np.random.default_rng(1).uniform(-1.3, 1.3, (200, 3))
    for model in (VertexQuadrature(method="dense"), FaceQuadrature(method="compiled")):
        rep = check_vjp(lambda x: model.forward(x, F, P)[0], lambda x, w: model.forward(x, F, P)[1](w), V * scale,
                        full=False)
        rep.raise_if_failed()


def test_quadratures_agree_with_winding_number_away_from_the_surface(template_2000):
    t = template_2000
    rng = np.random.default_rng(3)
    P = rng.uniform(t.V.min(0) - 10, t.V.max(0) + 10, (4000, 3))
    d = _meshes.igl.point_mesh_squared_distance(P, t.V, t.F)[0] ** 0.5
    P = P[d > 4.0]
    wn, _ = WindingNumber(fast=False).forward(t.V, t.F, P)
    assert set(np.unique(np.round(wn, 6))) <= {0.0, 1.0}
    for model in (VertexQuadrature(), FaceQuadrature()):
        o, _ = model.forward(t.V, t.F, P)
        # the quadrature error decays away from the surface but is not zero
        assert np.abs(o - wn).max() < 0.1 and np.abs(o - wn).mean() < 0.01


def test_winding_number_gradient_is_zero(template_small):
    t = template_small
    P = np.random.default_rng(0).uniform(-40, 40, (50, 3))
    o, vjp = WindingNumber().forward(t.V, t.F, P)
    assert vjp(np.ones(50)).shape == t.V.shape and not np.any(vjp(np.ones(50)))
    o2, _ = WindingNumber(fast=False).forward(t.V, t.F, P)
    np.testing.assert_allclose(o, o2, atol=5e-3)
