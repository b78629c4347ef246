"""What every occupancy model shares: a warning for an open mesh, none for a closed one."""

import warnings

import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import FaceQuadrature, VertexQuadrature


@pytest.fixture(scope="module", params=["template", "deformed"])
def mesh(request, template_small):
    if request.param == "template":
        return template_small.V, template_small.F
    return _meshes.deformed_template(template_small)


def test_open_mesh_warns():
    V, F = _meshes.icosphere(2)
    with pytest.warns(RuntimeWarning, match="boundary edges"):
        VertexQuadrature(method="dense").forward(V, F[1:], np.zeros((2, 3)) + 0.1)


def test_closed_mesh_does_not_warn(template_small):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        FaceQuadrature().forward(template_small.V, template_small.F, np.zeros((3, 3)))
