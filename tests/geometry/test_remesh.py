"""Isotropic remeshing through gpytoolbox, checked: closed in, closed out, good triangles, errors named."""

import numpy as np
import pytest

import _meshes
from meshrecon.geometry import good_angle_ratio
from meshrecon.geometry.remesh import isotropic_remesh
from meshrecon.geometry.topology import mesh_report


def test_a_sphere_remeshed_stays_a_closed_sphere_of_good_triangles():
    V, F = _meshes.icosphere(4, 10.0)
    V2, F2 = isotropic_remesh(V, F, 2.0)
    rep = mesh_report(V2, F2)
    assert rep.watertight and rep.genus == 0
    assert good_angle_ratio(V2, F2) >= 0.99
    np.testing.assert_allclose(np.linalg.norm(V2, axis=1), 10.0, atol=0.05)  # projected onto the input
    edges = np.linalg.norm(V2[F2[:, 0]] - V2[F2[:, 1]], axis=1)
    assert 1.4 < np.median(edges) < 2.4


def test_a_bad_edge_length_is_refused():
    V, F = _meshes.icosphere(1)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="edge_mm: expected a positive edge length"):
            isotropic_remesh(V, F, bad)
