"""The biventricular cycle from Python: the RV of every frame beside that frame's LV, its report, its errors."""


import numpy as np
import pytest

from meshrecon.biv import fit_biv_cycle
from meshrecon.biv.phantom import biv_cycle, biv_phantom
from meshrecon.fitting import FitOptions
from meshrecon.lv.phantoms import cine_lax, cine_stack
from meshrecon.outputs.biv import biv_cycle_report

FOV = 170.0


def _views(phs):
    return [cine_stack(phs, n_slices=10, fov=FOV), cine_lax(phs, "4ch", fov=FOV)]


def test_the_cycle_needs_the_rv_label_and_the_canonical_template():
    phs = biv_cycle(biv_phantom(), n_frames=4)
    views = _views(phs)
    with pytest.raises(ValueError, match="rv: the biventricular cycle needs"):
        fit_biv_cycle(views, FitOptions(myo=2, cavity=1))
    with pytest.raises(ValueError, match="template: the biventricular cycle uses"):
        fit_biv_cycle(views, FitOptions(myo=2, cavity=1, rv=3, template="my.ply"))


@pytest.mark.slow
def test_every_frame_has_its_rv_and_its_free_wall():
    """Two frames of the phantom with its free wall labelled 3.5 mm: RV volumes within 3 % of the truth, the wall
    fitted in each frame, RVEF from the largest and smallest RV."""
    phs = biv_cycle(biv_phantom(rv_wall_mm=3.5), n_frames=8)
    options = FitOptions(myo=2, cavity=1, rv=3, rv_myo=4, template="biv")
    r = fit_biv_cycle(_views(phs), options, frames=[0, 3], joint=False)
    rep = biv_cycle_report(r)
    truth = np.array([phs[f].rv_volume_ml() for f in (0, 3)])
    got = np.array([row["rv_ml"] for row in rep["frames"]])
    np.testing.assert_allclose(got, truth, rtol=0.03)
    assert rep["rvef_pct"] == pytest.approx(100 * (1 - got.min() / got.max()), abs=0.01)  # rounded to 3 decimals
    assert rep["rv"]["rv_ed_frame"] == 0 and rep["rv"]["rv_es_frame"] == 3
    assert all(3.0 <= row["rv_free_wall_mm"] <= 4.0 for row in rep["frames"])
    assert all(x.F is r.template.rv.F or np.array_equal(x.F, r.template.rv.F) for x in r.rv)
    assert r.lv.results[0].template is r.template.lv
