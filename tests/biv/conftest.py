"""The biventricular phantom's inputs and fits, made once per session (the fits take seconds)."""

import pytest

from meshrecon.biv.phantom import biv_end_systole, biv_phantom
from meshrecon.fitting import FitOptions

from _biv import phantom_inputs


@pytest.fixture(scope="session")
def biv_ed():
    return biv_phantom()


@pytest.fixture(scope="session")
def biv_es(biv_ed):
    return biv_end_systole(biv_ed)


@pytest.fixture(scope="session")
def biv_options():
    return FitOptions(myo=2, cavity=1, rv=3, template="biv", progress=False)


@pytest.fixture(scope="session")
def biv_fit_ed(biv_ed, biv_options):
    from meshrecon.biv import fit_biv

    vols = phantom_inputs(biv_ed)
    return fit_biv(vols, biv_options), vols
