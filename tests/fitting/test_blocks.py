"""Parameter blocks: each forward and pull-back, gradient-checked, and the unit scaling they promise."""

import numpy as np
import pytest

from meshrecon.fitting.base_rim import base_field
from meshrecon.fitting.blocks import BaseBlock, ModesBlock, PoseBlock, ShiftsBlock, VerticesBlock
from meshrecon.ghd import harmonic_basis
from meshrecon.ghd.rotation import quaternion_from_axis_angle
from meshrecon.testing import check_gradient

FD = dict(rel_step=1e-6, full=True)


@pytest.fixture(scope="module")
def basis(template_small):
    return harmonic_basis(template_small.V, template_small.F, n_modes=16)


def _check(block, upstream, x, rng, name, fd=FD):
    """<G, block.forward(x)> against block.pullback, with respect to x and to the upstream input."""
    out = block.forward(x, upstream)
    G = rng.standard_normal(out.shape)
    check_gradient(lambda z: (float(np.sum(G * block.forward(z, upstream))), block.pullback(z, upstream, G)[0]), x,
                   name=name, **fd).raise_if_failed()
    if upstream is not None:
        check_gradient(lambda Y: (float(np.sum(G * block.forward(x, Y))), block.pullback(x, Y, G)[1]), upstream,
                       name=name + "/upstream", rel_step=1e-6, full=False).raise_if_failed()


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_pose_block(template_small, rng, scale):
    q = quaternion_from_axis_angle([0.3, -1.0, 0.5], 0.7) * 1.3  # not unit: the block normalises inside R(q)
    pose = PoseBlock(q, 1.2, [3.0, -4.0, 5.0], radius_mm=30.0 * scale)
    Y = template_small.V * scale
    _check(pose, Y, pose.x0(), rng, "pose")


def test_pose_units_are_about_a_millimetre(template_small):
    pose = PoseBlock([1.0, 0, 0, 0], 1.0, np.zeros(3), radius_mm=30.0)
    V0 = pose.forward(pose.x0(), template_small.V)
    for i in range(1, 8):  # one unit of a coordinate moves the surface by O(1 mm), not O(30 mm)
        x = pose.x0()
        x[i] += 1.0
        rms = np.sqrt(np.mean(np.sum((pose.forward(x, template_small.V) - V0) ** 2, axis=1)))
        assert 0.5 < rms < 5.0, (i, rms)
    x = pose.x0()
    x[0] += 1.0  # the quaternion's norm: no motion at all (R(q) normalises)
    np.testing.assert_allclose(pose.forward(x, template_small.V), V0, atol=1e-9)


def test_modes_block(basis, rng):
    phi = rng.standard_normal((basis.n_modes, 3))
    m = ModesBlock(basis, phi, 9)
    _check(m, None, m.x0() + 0.1, rng, "modes")
    np.testing.assert_allclose(m.values(m.x0())[9:], phi[9:])  # the other modes are held
    x = m.x0()
    x[5] += 1.0  # one unit: 1 mm RMS displacement (orthonormal basis)
    d = m.forward(x) - m.forward(m.x0())
    assert np.sqrt(np.mean(np.sum(d**2, axis=1))) == pytest.approx(1.0, rel=1e-9)
    held = ModesBlock(basis, phi, 9, free=False)
    assert held.size == 0 and held.pullback(np.zeros(0), None, np.ones((basis.n_vertices, 3)))[0].size == 0


def test_base_block(template_small, rng):
    B = base_field(template_small)
    block = BaseBlock(B, [1.0, -2.0, 3.0])
    # linear in x: a large step has no truncation error and keeps the rounding of <G, Y> (~1e3) small
    _check(block, template_small.V + 0.1, block.x0(), rng, "base", dict(rel_step=1e-2, full=True))
    x = block.x0()
    x[1] += 1.0  # one unit of tilt: the rim's septal edge rises 1 mm (the rim's mean radius)
    d = block.forward(x, template_small.V) - block.forward(block.x0(), template_small.V)
    assert np.abs(d).max() == pytest.approx(1.0, rel=0.15)
    held = BaseBlock(B, [1.0, 0, 0], free=False)
    assert held.size == 0 and held.pullback(np.zeros(0), template_small.V, np.ones_like(template_small.V))[0].size == 0


def test_vertices_block(template_small, rng):
    b = VerticesBlock(template_small.V)
    assert b.size > 400  # too many unknowns for a full finite-difference Jacobian: random directions
    _check(b, None, b.x0(), rng, "vertices", fd=dict(rel_step=1e-6, full=False, n_directions=8))
    G = rng.standard_normal(template_small.V.shape)
    np.testing.assert_array_equal(b.pullback(b.x0(), None, G)[0], G.ravel())


def _shifts(rng, groups=None):
    S = 5
    axes = np.zeros((S, 2, 3))
    for s in range(S):
        Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        axes[s] = Q[:, 0], Q[:, 1]
    sid = rng.integers(0, S, 60)
    shifted = np.array([True, True, False, True, True])
    return ShiftsBlock(rng.standard_normal((60, 3)), sid, axes, shifted, rng.standard_normal((S, 2)), groups)


@pytest.mark.parametrize("gauge", [False, True], ids=["free", "mean-zero"])
def test_shifts_block(rng, gauge):
    b = _shifts(rng, np.array([0, 0, -1, 0, 0]) if gauge else None)
    _check(b, None, b.x0() + 0.3, rng, "shifts")
    vals = b.values(b.x0() + 0.3)
    assert np.all(vals[2] == b.shifts[2])  # the reference slice does not move
    if gauge:
        np.testing.assert_allclose(vals[b.index].mean(axis=0), 0.0, atol=1e-12)
    # a shift moves the points of its slice back along the slice's own axes, by that many mm
    x = b.x0()
    P0 = b.forward(x)
    x[0] += 1.0
    moved = np.linalg.norm(b.forward(x) - P0, axis=1)
    first = b.index[0]
    if not gauge:
        np.testing.assert_allclose(moved[b.sid == first], 1.0)
        assert np.all(moved[b.sid != first] == 0)


def test_template_precompute_refuses_an_open_template(template_small):
    from meshrecon.fitting.precompute import template_precompute
    from meshrecon.lv.template import Template, template_from_recipe

    holed = Template(V=template_small.V, F=template_small.F[1:])
    with pytest.raises(ValueError, match="boundary edges \\(holes\\); the occupancies need a closed surface"):
        template_precompute(holed, 9)
    pre = template_precompute(template_small, 9)
    assert pre.basis.n_modes == 9 and pre.thickness is not None and pre.cavity is not None
    again = template_from_recipe(template_small.recipe)
    np.testing.assert_array_equal(again.F, template_small.F)
    with pytest.raises(ValueError, match="unknown template generator"):
        template_from_recipe({"generator": "heart_from_nowhere"})
