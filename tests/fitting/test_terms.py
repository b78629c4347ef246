import numpy as np
import pytest

import _meshes
from meshrecon.geometry import edge_lengths, enclosed_volume
from meshrecon.fitting.terms import (
    angle_quality_penalty,
    cavity_volume,
    chamfer_term,
    edge_term,
    laplacian_term,
    min_thickness_constraint,
    plane_height_penalty,
    thickness_penalty,
    thickness_precompute,
    volume_term,
    wall_thickness,
)
from meshrecon.lv.template import cavity_mesh
from meshrecon.testing import check_gradient

FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False)


@pytest.fixture(scope="module")
def deformed(template_small):
    return _meshes.deformed_template(template_small, amplitude=1.0)


def test_thickness_of_the_template_matches_its_shape(template_2000):
    t = template_2000
    th, _ = wall_thickness(t.V, thickness_precompute(t))
    assert th.min() > 4.0 and th.max() < 9.0
    sh = t.shape
    # at the equator the wall is epi_radius - endo_radius thick
    eq = np.abs(t.V[thickness_precompute(t).query, 2] + sh.base_height) < 2.0
    assert np.median(th[eq]) == pytest.approx(sh.epi_radius - sh.endo_radius, abs=0.3)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_term_gradients(deformed, template_small, scale):
    V, F = deformed
    t = template_small
    pre = thickness_precompute(t)
    Vs = V * scale
    terms = {
        "thickness_penalty": lambda x: thickness_penalty(x, pre, min_mm=7.0 * scale, softness_mm=0.5 * scale),
        "min_thickness": lambda x: min_thickness_constraint(x, pre, 4.0 * scale, 0.25 * scale),
        "volume": lambda x: volume_term(x, F, 120.0 * scale**3),
        "cavity_volume": lambda x: cavity_volume(x, t),
        "chamfer": lambda x: chamfer_term(x, F, scale * (t.V[::3] + 0.3), scale * t.V, t.F),
        "laplacian": lambda x: laplacian_term(x, F, scale * t.V),
        "edges": lambda x: edge_term(x, F, scale * edge_lengths(t.V, t.F)),
        # a narrow range, so that many corners of the deformed template are outside it
        "angle_quality": lambda x: angle_quality_penalty(x, F, (55.0, 65.0), weight=3.0),
        # the rim's mean height above a tilted plane, off its centre (the prior of an unseen base)
        "plane_height": lambda x: plane_height_penalty(x, np.arange(0, len(x), 7), scale * np.array([1.0, -2.0, 3.0]),
                                                       np.array([0.2, -0.1, 1.0]), 4.0 * scale, weight=0.3),
    }
    for name, fn in terms.items():
        rep = check_gradient(fn, Vs, name=name, **FD)
        rep.raise_if_failed()


def test_cavity_volume_matches_the_cavity_mesh(template_2000):
    t = template_2000
    vol, _ = cavity_volume(t.V, t)
    Vc, Fc = cavity_mesh(t)
    assert vol == pytest.approx(enclosed_volume(Vc, Fc))
    assert vol / 1000 == pytest.approx(t.shape.cavity_volume_ml, rel=0.02)  # inscribed polyhedron


def test_analytic_values(template_small):
    t = template_small
    v = enclosed_volume(t.V, t.F) / 1000.0
    assert volume_term(t.V, t.F, v)[0] == pytest.approx(0.0, abs=1e-20)
    # Laplacian of a displacement: blind to translations, quadratic in the displacement
    D = _meshes.deformed_template(t, amplitude=1.0)[0] - t.V
    one = laplacian_term(t.V + D, t.F, t.V)[0]
    assert one > 0 and laplacian_term(t.V + 2 * D + [5.0, -3.0, 1.0], t.F, t.V)[0] == pytest.approx(4 * one)
    # every edge 10 % longer: ((l - l0) / l0)^2 = 0.01 on every edge
    assert edge_term(1.1 * t.V, t.F, edge_lengths(t.V, t.F), weight=2.0)[0] == pytest.approx(0.02)
    assert chamfer_term(t.V, t.F, t.V, t.V, t.F)[0] == pytest.approx(0.0, abs=1e-18)
    # concentric spheres 1 mm apart: every distance is 1 mm (to the polyhedral error), both ways
    S, SF = _meshes.icosphere(4, radius=10.0)
    from meshrecon.geometry import surface_points

    c = chamfer_term(S * 1.1, SF, surface_points(S, SF, 4000, seed=1), S, SF)[0]
    assert c == pytest.approx(2.0, rel=0.03)


def test_bad_inputs(template_small):
    from meshrecon.lv.template import Template

    bare = Template(V=template_small.V, F=template_small.F)
    with pytest.raises(ValueError, match="regions"):
        thickness_precompute(bare)
    with pytest.raises(ValueError, match="min_mm"):
        thickness_penalty(template_small.V, thickness_precompute(template_small), min_mm=-1.0)
    with pytest.raises(ValueError, match="target_ml"):
        volume_term(template_small.V, template_small.F, 0.0)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_wall_thickness_vjp_at_the_undeformed_template(template_small, scale):
    """The soft-minimum thickness is differentiable where fits start (ties between faces included)."""
    from meshrecon.testing import check_vjp

    pre = thickness_precompute(template_small)
    V = template_small.V * scale
    rep = check_vjp(lambda x: wall_thickness(x, pre, 0.1 * scale)[0], lambda x, w: wall_thickness(x, pre, 0.1 * scale)[1](w),
                    V, name="wall_thickness", **FD)
    rep.raise_if_failed()
    rep = check_gradient(lambda x: thickness_penalty(x, pre, min_mm=7.0 * scale, softness_mm=0.5 * scale,
                                                     temperature_mm=0.1 * scale), V, name="penalty@template", **FD)
    rep.raise_if_failed()
    assert np.median(rep.taylor_slopes) > 1.9


@pytest.mark.parametrize("min_mm", [2.0, 6.0, 7.0, 12.0])
def test_thickness_penalty_skips_exactly_the_vertices_that_cannot_count(deformed, template_small, min_mm):
    from meshrecon.fitting.terms import _smooth_hinge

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
    from meshrecon.fitting.terms import _smooth_hinge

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


def test_scatter_barycentric_is_the_adjoint_of_barycentric_interpolation(template_small, rng):
    from meshrecon.dvs.closest import closest_points, scatter_barycentric
    from meshrecon.testing import check_vjp

    t = template_small
    P = t.V[::5] + rng.normal(0.0, 2.0, t.V[::5].shape)
    cp = closest_points(P, t.V, t.F)

    def interpolate(V):  # the closest points as a function of the vertices, faces and weights held
        return np.einsum("nc,nck->nk", cp.bary, V[cp.corners])

    check_vjp(interpolate, lambda V, G: scatter_barycentric(cp, G, V.shape[0]), t.V, name="scatter_barycentric",
              full=False).raise_if_failed()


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


def test_plane_height_is_the_mean_height_of_the_chosen_vertices():
    V = np.array([[0.0, 0, 1], [5, 0, 3], [0, 5, 20]])
    v, g = plane_height_penalty(V, [0, 1], np.zeros(3), np.array([0.0, 0.0, 2.0]), sigma_mm=2.0, weight=0.5)
    assert v == pytest.approx(0.5 * 2.0**2 / 2.0**2)  # h = (1 + 3) / 2 = 2 mm above z = 0
    assert np.allclose(g[:2], [[0, 0, 0.25], [0, 0, 0.25]]) and not g[2].any()  # 2 w h / sigma^2 / 2 along n
    with pytest.raises(ValueError, match="sigma_mm"):
        plane_height_penalty(V, [0], np.zeros(3), np.array([0.0, 0, 1]), sigma_mm=0.0)
