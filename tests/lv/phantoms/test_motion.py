"""The phantom in motion: end-systole and the cardiac cycle."""

import numpy as np
import pytest

from meshrecon.lv.phantoms import end_systole


def test_end_systole_contracts_and_keeps_the_wall(ed):
    es = end_systole(ed)
    ef = 1 - es.cavity_volume_ml / ed.cavity_volume_ml
    assert 0.45 < ef < 0.65
    assert es.myocardial_volume_ml == pytest.approx(ed.myocardial_volume_ml, rel=1e-3)
    assert es.endo[2] < ed.endo[2] and es.endo[0] < ed.endo[0]


def test_cardiac_cycle_is_incompressible_with_analytic_volumes(ed):
    from meshrecon.lv.phantoms import cardiac_cycle, contraction, cycle_strains, end_systole

    ph = cardiac_cycle(ed, 25)
    myo = np.array([p.myocardial_volume_ml for p in ph])
    cav = np.array([p.cavity_volume_ml for p in ph])
    assert np.ptp(myo) / myo.mean() < 1e-12  # the wall volume is constant to rounding
    assert int(np.argmax(cav)) == 0 and int(np.argmin(cav)) == 9  # ES at 35 % of the cycle
    assert cav[9] == pytest.approx(end_systole(ed).cavity_volume_ml, rel=0.01)
    assert contraction(0.0) == 0.0 and contraction(0.35) == pytest.approx(1.0) and contraction(1.0) == 0.0
    st = cycle_strains(ph)
    assert st["gls_endo"][0] == 0 and -20 < st["gls_endo"].min() < -10 and -35 < st["gcs_endo"].min() < -20
    assert np.all(st["gcs_mid"][1:] > st["gcs_endo"][1:])  # mid-wall shortens less than the endocardium
    with pytest.raises(ValueError, match="es_fraction"):
        contraction(0.2, 1.5)
