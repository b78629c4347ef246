"""The RV free wall: its block's pull-backs to the thickness and to the endocardium, the wall's data term,
the band constraints, and the wall fitted on the phantom (recovered within the band, held at its edge)."""

import numpy as np
import pytest
from dataclasses import replace

from meshrecon.biv.fit import fit_biv, fit_rv_wall, rv_samples
from meshrecon.biv.phantom import biv_phantom
from meshrecon.biv.template import rv_template
from meshrecon.biv.wall import (BAND_SHARPNESS, RVWallBlock, WallBandConstraint, WallDataTerm, free_wall_weights,
                                soft_extreme, thickness_fields)
from meshrecon.dvs.occupancy import SignedDistance
from meshrecon.dvs.sampling import SampleSet
from meshrecon.fitting import FitOptions
from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.testing import check_gradient, check_vjp
from meshrecon.outputs import biv_report

from _biv import phantom_inputs

FD = dict(rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=6)


@pytest.fixture(scope="module")
def wall():
    t = rv_template(600)
    basis = harmonic_basis(t.V, t.F, n_modes=16)
    w = free_wall_weights(t.F, t.vertex_regions)
    block = RVWallBlock(t.F, w, thickness_fields(basis, 8), 3.5,
                        c=0.3 * np.random.default_rng(1).standard_normal(8))
    return t, block


def test_free_wall_weights_are_one_inside_and_zero_off_the_free_wall(wall):
    t, block = wall
    assert np.all(block.w[t.vertex_regions != 4] == 0.0)
    assert block.w.max() == pytest.approx(1.0) and np.mean(block.w[t.vertex_regions == 4] > 0.99) > 0.3


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_wall_block_pullback_to_the_thickness(wall, scale):
    t, block = wall
    V = scale * t.V
    x = block.x0()
    # linear in x: central differences are exact up to rounding, so a large step
    check_vjp(lambda z: block.forward(z, V), lambda z, G: block.pullback(z, V, G)[0], x, name=f"wall/x/{scale}",
              rel_step=1e-3, full=True).raise_if_failed()


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_wall_block_pullback_to_the_endocardium(wall, scale):
    t, block = wall
    x = block.x0()
    check_vjp(lambda V: block.forward(x, V), lambda V, G: block.pullback(x, V, G)[1], scale * t.V,
              name=f"wall/V/{scale}", **FD).raise_if_failed()


def test_wall_data_term_to_both_surfaces(wall):
    t, block = wall
    rng = np.random.default_rng(4)
    W = block.forward(block.x0(), t.V)
    P = W[rng.choice(t.n_vertices, 300)] + rng.normal(0, 1.5, (300, 3))
    y = (rng.random(300) < 0.4).astype(float)
    s = SampleSet(P, y, np.ones(300), np.zeros(300, np.int64), np.zeros(300, np.int64))
    term = WallDataTerm(s, SignedDistance(tau=1.0, sign="pseudonormal"), t.F)
    state = {"V": t.V, "W": W}
    for key in ("V", "W"):
        def f(z, key=key):
            v, cot = term({**state, key: z})
            return v, cot[key]

        check_gradient(f, state[key], name=f"wall data/{key}", **FD).raise_if_failed()


def test_soft_extreme_bounds_the_extreme_and_its_gradient():
    t = np.random.default_rng(0).uniform(2, 5, 200)
    for largest in (True, False):
        v, p = soft_extreme(t, BAND_SHARPNESS, largest)
        ext = t.max() if largest else t.min()
        assert 0 <= (v - ext) * (1 if largest else -1) <= np.log(t.size) / BAND_SHARPNESS
        check_gradient(lambda z, lg=largest: soft_extreme(z, BAND_SHARPNESS, lg), t, name=f"soft/{largest}",
                       **FD).raise_if_failed()
        assert p.sum() == pytest.approx(1.0)


def test_band_constraints_are_gradient_checked(wall):
    t, block = wall
    idx = np.flatnonzero(block.w > 0.5)
    for c in (WallBandConstraint(block, idx, 3.0, upper=False), WallBandConstraint(block, idx, 4.0, upper=True)):
        def f(x, c=c):
            v, cot = c({"rv_wall": x})
            return v, cot["rv_wall"]

        check_gradient(f, block.x0(), name=c.name, **FD).raise_if_failed()
        assert c.name in ("rv_wall>=3mm", "rv_wall<=4mm")


@pytest.fixture(scope="module")
def labelled():
    """The phantom with its free wall labelled 6 mm thick (4), and its LV and RV fitted."""
    ph = biv_phantom(rv_wall_mm=6.0)
    vols = phantom_inputs(ph)
    r = fit_biv(vols, FitOptions(myo=2, cavity=1, rv=3, template="biv", progress=False))
    return ph, vols, r


@pytest.mark.slow
def test_the_wall_is_recovered_within_a_wide_band_and_held_by_a_narrow_one(labelled):
    ph, vols, r = labelled
    samples = rv_samples(vols, r.lv, 4, 10.0)
    wide = fit_rv_wall(r.template, r.rv, samples, FitOptions(myo=2, rv=3, rv_myo=4, rv_wall_mm=(2.0, 8.0)))
    free = wide.weights > 0.5
    assert np.median(wide.thickness[free]) == pytest.approx(6.0, abs=0.3)  # 6.03 measured
    narrow = fit_rv_wall(r.template, r.rv, samples, FitOptions(myo=2, rv=3, rv_myo=4, rv_wall_mm=(3.0, 4.0)))
    t = narrow.thickness[narrow.weights > 0.5]
    assert t.max() <= 4.0 + 1e-3 and t.min() >= 3.0 - 1e-3  # a real constraint: the label says 6 mm
    assert t.max() > 3.8


@pytest.mark.slow
def test_every_wall_stage_where_the_fit_really_is(labelled):
    """The wall's objective and both constraints at the state each stage starts from (the first at the band's
    centre, the second where the first ended), as MMA is handed them."""
    ph, vols, r = labelled
    samples = rv_samples(vols, r.lv, 4, 10.0)
    seen = []

    def check(k, st, obj, cons):
        x0 = obj.x0()
        check_gradient(obj, x0, name=f"wall/{st.name}", scale=1.0, rel_step=1e-6, taylor_rel_step=1e-3, full=True,
                       ).raise_if_failed()
        for c in cons:
            check_gradient(c.fun, x0, name=f"wall/{st.name}/{c.name}", scale=1.0, rel_step=1e-6, taylor_rel_step=1e-3,
                           full=True).raise_if_failed()
        seen.append(k)

    fit_rv_wall(r.template, r.rv, samples, FitOptions(myo=2, rv=3, rv_myo=4, rv_wall_mm=(2.0, 8.0)), before=check)
    assert seen == [0, 1]


@pytest.mark.slow
def test_the_biv_fit_reads_the_rv_myocardium_label(labelled):
    ph, vols, _ = labelled
    r = fit_biv(vols, FitOptions(myo=2, cavity=1, rv=3, rv_myo=4, rv_wall_mm=(2.0, 8.0), template="biv"))
    assert r.rv.wall is not None and r.rv_myo_label == 4
    rep = biv_report(r)["thickness_mm"]
    assert rep["rv_free_wall_fitted"] and rep["rv_free_wall"] == pytest.approx(6.0, abs=0.3)
    assert rep["rv_free_wall_dice"] > 0.7
    with pytest.raises(ValueError, match="--rv-myo: label value 9 not present"):
        fit_biv(vols, FitOptions(myo=2, cavity=1, rv=3, rv_myo=9, template="biv"))
    with pytest.raises(ValueError, match="rv_wall_mm"):
        replace(FitOptions(myo=2), rv_wall_mm=(4.0, 3.0))
