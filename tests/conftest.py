import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import _meshes  # noqa: E402

from meshrecon.templates import lv_template  # noqa: E402

SCALES = [0.01, 1.0, 100.0]


@pytest.fixture(scope="session")
def template_small():
    return lv_template(800)


@pytest.fixture(scope="session")
def template_2000():
    return lv_template(2000)


@pytest.fixture(params=["bumpy_sphere", "template"])
def smooth_mesh(request, template_small):
    """A curved closed mesh: a bumpy icosphere or the 800-face LV template (unit scale)."""
    if request.param == "template":
        V = template_small.V / 40.0  # about unit size; tests multiply by their scale
        return V, template_small.F
    return _meshes.bumpy_sphere()


@pytest.fixture(params=SCALES, ids=lambda s: f"scale{s:g}")
def scale(request):
    return request.param


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
