"""The biventricular fit: the LV as the LV-only fit, the RV cavity's volume on the phantom, every RV stage's
assembled objective gradient-checked where the fit starts it, and the errors."""

import numpy as np
import pytest
from dataclasses import replace

from meshrecon.biv.fit import RV_BUDGET, fit_biv, fit_rv, rv_basis, rv_samples
from meshrecon.biv.template import biv_template
from meshrecon.biv.terms import SeparationTerm
from meshrecon.fitting import fit_labels
from meshrecon.geometry import good_angle_ratio
from meshrecon.geometry.topology import mesh_report
from meshrecon.testing import check_gradient

from _biv import phantom_inputs
from _terms import STAGE_FD


@pytest.mark.slow
def test_the_rv_cavity_of_the_phantom(biv_fit_ed, biv_ed, biv_options):
    r, vols = biv_fit_ed
    truth = biv_ed.rv_volume_ml()  # 120.37 ml
    vol = mesh_report(r.rv.V, r.rv.F).signed_volume / 1000.0
    assert abs(vol / truth - 1.0) < 0.005, (vol, truth)  # +0.11 % measured (bench_biv.py); the bar is 3 %
    for V, F in ((r.rv.V, r.rv.F), (r.lv.V, r.lv.F)):
        rep = mesh_report(V, F)
        assert rep.watertight and rep.genus == 0
        assert good_angle_ratio(V, F) >= 0.95
    # the LV is the LV-only fit's, exactly
    lv = fit_labels(vols, replace(biv_options, template="lv"))
    np.testing.assert_array_equal(lv.V, r.lv.V)
    assert r.rv.F.shape[0] == r.template.rv.n_faces and r.template.lv is r.lv.template


@pytest.mark.slow
def test_every_rv_stage_where_the_fit_really_is(biv_fit_ed):
    """Each RV stage's objective at the state it starts from in a real fit (the earlier stages run first):
    the data term, the separation from the LV (with vertices inside it), the triangle quality."""
    r, vols = biv_fit_ed
    lv = r.lv  # the LV-only fit's (test_the_rv_cavity_of_the_phantom)
    template = biv_template(rv_faces=1000, lv=lv.template)
    samples = rv_samples(vols, lv, 3)
    seen = []

    def check(k, st, obj):
        names = {type(t).__name__ for t in obj.terms}
        assert {"DataTerm", "SeparationTerm"} <= names
        assert ("AngleQualityTerm" in names) == (st.modes != 0)
        x0 = obj.x0()
        if k == 0:  # the cold start sits on the template's mirror symmetry; checked 0.05 mm off it
            x0 = x0 + 0.05 * np.random.default_rng(0).standard_normal(x0.size)
        rep = check_gradient(obj, x0, name=f"rv/{st.name}", scale=1.0, **STAGE_FD)
        rep.raise_if_failed()
        sep = next(t for t in obj.terms if isinstance(t, SeparationTerm))
        seen.append(sep(obj.state(x0))[0])

    fit_rv(template, lv, samples, lv.options, before=check)
    assert len(seen) == len(lv.options.stages)
    assert max(seen) > 0  # the separation bites somewhere: its gradient was part of a check


def test_rv_samples_are_moved_by_the_lv_fits_slice_shifts(biv_ed):
    vols = phantom_inputs(biv_ed)

    class Shifted:  # what rv_samples reads of an LV fit
        options = replace(__import__("meshrecon").FitOptions(myo=2), seed=0)

        @staticmethod
        def slice_shifts():
            return {(0, 4): np.array([1.5, -2.0, 0.0])}

    plain = rv_samples(vols, type("NoShift", (), {"options": Shifted.options, "slice_shifts": staticmethod(dict)}), 3)
    moved = rv_samples(vols, Shifted, 3)
    d = plain.points - moved.points
    on = np.array([plain.slices[i] for i in plain.slice_ids])
    hit = (on[:, 0] == 0) & (on[:, 2] == 4)
    assert hit.any()
    np.testing.assert_allclose(d[hit], np.broadcast_to([1.5, -2.0, 0.0], d[hit].shape))
    np.testing.assert_array_equal(d[~hit], 0.0)


def test_biv_fit_errors_name_the_input(biv_ed, biv_options):
    vols = phantom_inputs(biv_ed)
    with pytest.raises(ValueError, match="rv: the biventricular fit needs"):
        fit_biv(vols, replace(biv_options, rv=None))
    with pytest.raises(ValueError, match="model: the biventricular fit is a GHD fit"):
        fit_biv(vols, replace(biv_options, model="coord"))
    with pytest.raises(ValueError, match="template: the biventricular fit uses"):
        fit_biv(vols, replace(biv_options, template="my.ply"))
    with pytest.raises(ValueError, match="--rv: label value 7 not present"):
        fit_biv(vols, replace(biv_options, rv=7))
    with pytest.raises(ValueError, match="fit_biv"):
        fit_labels(vols, biv_options)


def test_the_rv_is_fitted_around_a_given_lv_fit(biv_fit_ed, biv_options):
    """``fit_biv(..., lv=)``: the LV-only fit that exists already is not made again; the result is the same."""
    r, vols = biv_fit_ed
    again = fit_biv(vols, biv_options, lv=r.lv)
    assert again.lv is r.lv
    np.testing.assert_array_equal(again.rv.V, r.rv.V)
    with pytest.raises(ValueError, match=r"lv: that fit was made with other options than these \(thickness_mm differ\)"):
        fit_biv(vols, replace(biv_options, thickness_mm=3.0), lv=r.lv)
    with pytest.raises(ValueError, match=r"lv: that fit read 3 input\(s\), these are 2"):
        fit_biv(vols[:2], biv_options, lv=r.lv)
    with pytest.raises(TypeError, match="lv: expected the LV-only fit"):
        fit_biv(vols, biv_options, lv=r)


def test_rv_basis_and_budget():
    b = biv_template(2000, 1000)
    basis = rv_basis(b, 49)
    assert basis.n_modes == 49 and basis.U.shape[0] == b.rv.n_vertices
    assert 0 < RV_BUDGET <= 1
