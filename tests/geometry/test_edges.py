import igl
import numpy as np

import _meshes
from meshrecon import geometry as G


def test_edges_match_libigl_and_euler():
    V, F = _meshes.icosphere(2)
    E = G.mesh_edges(F)
    Ei = np.sort(igl.edges(F), axis=1)
    assert {tuple(e) for e in E} == {tuple(e) for e in Ei}
    assert V.shape[0] - E.shape[0] + F.shape[0] == 2


def test_edge_lengths_of_unit_cube():
    V, F = _meshes.unit_cube()
    ell = G.edge_lengths(V, F)
    assert sorted(set(np.round(ell, 12))) == [1.0, round(np.sqrt(2), 12)]


def test_mesh_edges_validates_indices():
    import pytest

    with pytest.raises(ValueError, match="indices must lie in"):
        G.mesh_edges(np.array([[0, 1, 5]]), n_vertices=3)
