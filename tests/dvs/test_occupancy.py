
import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import (BAND_WIDTH, FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature, sharpen)
from meshrecon.testing import check_gradient, check_vjp

# Small FD steps: mixed-Voronoi areas kink at right angles and the distance at the
# medial surface; the template has angles 0.1 degrees from 90.
FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=4)


@pytest.fixture(scope="module", params=["template", "deformed"])
def mesh(request, template_small):
    if request.param == "template":
        return template_small.V, template_small.F
    return _meshes.deformed_template(template_small)


@pytest.fixture(scope="module")
def points(mesh):
    return _meshes.band_points(*mesh, n=300, width=2.5)


MODELS = [
    VertexQuadrature(method="dense"),
    VertexQuadrature(method="fmm", eps=1e-12),
    VertexQuadrature(method="compiled"),
    VertexQuadrature(areas="barycentric", method="dense"),
    FaceQuadrature(method="dense"),
    FaceQuadrature(method="fmm", eps=1e-12),
    FaceQuadrature(method="compiled"),
    VertexQuadrature(method="tree", theta=0.6),
    FaceQuadrature(method="tree", theta=0.6),
    VertexQuadrature(method="compiled", core=1.0),  # the regularised kernel of the quadrature fits
    FaceQuadrature(method="compiled", core=1.0),
    FaceQuadrature(method="tree", theta=0.6, core=1.0),
    VertexQuadrature(method="dense", core=0.5),
    SignedDistance(tau=1.5),
    SignedDistance(tau=1.5, sign="pseudonormal"),
    SignedDistance(tau=0.4, sign="pseudonormal", profile="band"),  # its narrow band warm: the checks move the mesh
]


@pytest.mark.parametrize("model", MODELS, ids=lambda m: repr(m))
def test_occupancy_vjp(model, mesh, points):
    V, F = mesh
    rep = check_vjp(lambda x: model.forward(x, F, points)[0], lambda x, w: model.forward(x, F, points)[1](w), V, **FD)
    rep.raise_if_failed()
    assert rep.max_rel_error <= 1e-6


@pytest.mark.parametrize("model", MODELS + [SoftOccupancy(FaceQuadrature(method="compiled"), beta=8.0)],
                         ids=lambda m: repr(m))
def test_occupancy_vjp_to_the_query_points(model, mesh, points):
    """``vjp.to_points(g)``: the pull-back to the sample points (what slice shifts move)."""
    V, F = mesh
    rep = check_vjp(lambda P: model.forward(V, F, P)[0], lambda P, w: model.forward(V, F, P)[1].to_points(w),
                    points, **FD)
    rep.raise_if_failed()
    assert rep.max_rel_error <= 1e-6
    o, vjp = model.forward(V, F, points)
    g = np.random.default_rng(0).standard_normal(o.shape)
    assert vjp(g).shape == V.shape and vjp.to_points(g).shape == points.shape  # one array each, always


@pytest.mark.parametrize("kind", ["tanh", "sigmoid", "none"])
def test_sharpened_occupancy_vjp(kind, mesh, points):
    V, F = mesh
    soft = SoftOccupancy(VertexQuadrature(method="compiled"), beta=8.0, kind=kind)
    rep = check_vjp(lambda x: soft.forward(x, F, points)[0], lambda x, w: soft.forward(x, F, points)[1](w), V, **FD)
    rep.raise_if_failed()


def test_signed_distance_on_a_sphere():
    V, F = _meshes.icosphere(5, radius=20.0)
    P = np.array([[0, 0, 15.0], [0, 0, 25.0], [22.0, 0, 0], [0, 19.0, 0]])
    tau = 2.0
    o, _ = SignedDistance(tau).forward(V, F, P)
    d = np.linalg.norm(P, axis=1) - 20.0
    np.testing.assert_allclose(o, 1 / (1 + np.exp(d / tau)), atol=2e-3)


@pytest.mark.parametrize("sign", ["pseudonormal", "winding"])
def test_the_narrow_band_gives_exactly_a_fresh_evaluation(template_2000, sign):
    """Moves below the band's width reuse the reference (fewer points queried), moves beyond renew it;
    values and both pull-backs are identical to a model that has seen nothing."""
    t = template_2000
    rng = np.random.default_rng(2)
    P = t.V[rng.integers(0, t.n_vertices, 4000)] + rng.normal(0.0, 4.0, (4000, 3))
    model = SignedDistance(0.4, sign=sign, profile="band")
    model.forward(t.V, t.F, P)
    w = BAND_WIDTH * 0.4
    for step, shift in ((0.2, 0.0), (0.5, 0.3), (3.0, 0.0)):
        V = t.V + step * rng.standard_normal(t.V.shape) / 3.0
        Q = P + shift * rng.standard_normal(P.shape) / 3.0
        queried = model._queried(V, Q)
        if step < w / 3:
            assert queried is not None and 0 < queried.size < P.shape[0] // 2  # most points saturated
        o, vjp = model.forward(V, t.F, Q)
        o1, vjp1 = SignedDistance(0.4, sign=sign, profile="band").forward(V, t.F, Q)
        np.testing.assert_array_equal(o, o1)
        g = rng.standard_normal(P.shape[0])
        for a, b in ((vjp(g), vjp1(g)), (vjp.to_points(g), vjp1.to_points(g))):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    assert np.any(o == 0.0) and np.any(o == 1.0)  # saturated points: exactly 0 or 1


def test_band_profile_matches_the_sigmoid_at_the_surface():
    from meshrecon.dvs.occupancy import _profile

    d = np.array([-10.0, -BAND_WIDTH, -0.1, 0.0, 0.1, BAND_WIDTH, 10.0])
    o, do = _profile(d, 1.0, "band")
    s, ds = _profile(d, 1.0, "sigmoid")
    assert o.tolist()[:2] == [1.0, 1.0] and o.tolist()[-2:] == [0.0, 0.0] and o[3] == 0.5
    assert do[3] == pytest.approx(ds[3]) == pytest.approx(-0.25)  # the same slope at d = 0
    np.testing.assert_allclose(o[2:5], s[2:5], atol=2e-4)
    with pytest.raises(ValueError, match="profile"):
        SignedDistance(profile="step")


def test_pseudonormal_sign_equals_the_winding_number_on_a_closed_mesh(template_2000):
    """The fits' one-search sign agrees with the winding number's, point for point."""
    t = template_2000
    P = np.random.default_rng(5).uniform(t.V.min(0) - 8, t.V.max(0) + 8, (20000, 3))
    a, _ = SignedDistance(0.5).forward(t.V, t.F, P)
    b, _ = SignedDistance(0.5, sign="pseudonormal").forward(t.V, t.F, P)
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="sign: expected one of 'winding', 'pseudonormal'"):
        SignedDistance(sign="normal")


def test_sharpen_values_and_derivative():
    o = np.linspace(-0.2, 1.2, 15)
    for kind in ("tanh", "sigmoid"):
        s, ds = sharpen(o, 12.0, kind)
        assert s[7] == pytest.approx(0.5) and np.all(np.diff(s) > 0) and np.all((s > 0) & (s < 1))
        rep = check_gradient(lambda x: (float(np.sum(sharpen(x, 12.0, kind)[0] ** 2)),
                                        2 * sharpen(x, 12.0, kind)[0] * sharpen(x, 12.0, kind)[1]), o + 0.013)
        rep.raise_if_failed()
    np.testing.assert_allclose(sharpen(o, 6.0, "tanh")[0], sharpen(o, 12.0, "sigmoid")[0])


def test_bad_parameters_and_inputs(template_small):
    t = template_small
    with pytest.raises(ValueError, match="beta: slope 10000000.0 is absurd"):
        SoftOccupancy(VertexQuadrature(), beta=1e7)
    with pytest.raises(ValueError, match="beta"):
        sharpen(np.zeros(3), -1.0)
    with pytest.raises(ValueError, match="kind"):
        sharpen(np.zeros(3), 1.0, "relu")
    with pytest.raises(ValueError, match="tau: a band of 1e-06 mm is absurd"):
        SignedDistance(tau=1e-6)
    with pytest.raises(ValueError, match="tau"):
        SignedDistance(tau=-1.0)
    with pytest.raises(ValueError, match="areas"):
        VertexQuadrature(areas="cotan")
    with pytest.raises(ValueError, match="method"):
        FaceQuadrature(method="gpu")
    with pytest.raises(ValueError, match="FaceQuadrature: method='fmm' has no regularised kernel, got core=1.0 mm"):
        FaceQuadrature(method="fmm", core=1.0)
    with pytest.raises(ValueError, match="core"):
        VertexQuadrature(core=-0.5)
    with pytest.raises(ValueError, match="P: expected finite values"):
        VertexQuadrature().forward(t.V, t.F, np.array([[0.0, np.nan, 0.0]]))
    with pytest.raises(ValueError, match="P: expected at least one point"):
        SignedDistance().forward(t.V, t.F, np.zeros((0, 3)))
    with pytest.raises(ValueError, match="indices must lie in"):
        FaceQuadrature().forward(t.V, t.F + 10_000, np.zeros((1, 3)))
    o, vjp = VertexQuadrature().forward(t.V, t.F, np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"g: expected shape \(4\)"):
        vjp(np.ones(3))
