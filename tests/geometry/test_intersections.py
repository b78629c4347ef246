"""Self-intersections: the same pairs as Open3D's test, on meshes with none, a few and many."""

import numpy as np
import pytest

from meshrecon.evaluation.metrics import self_intersections
from meshrecon.geometry.intersections import self_intersecting_pairs
from meshrecon.lv.template import REGION_ENDO


def _open3d_pairs(V, F):
    import open3d as o3d

    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32)))
    return {tuple(p) for p in np.sort(np.asarray(m.get_self_intersecting_triangles()), axis=1)}


@pytest.mark.parametrize("amplitude", [0.0, 0.5, 1.5, 3.0])
def test_the_same_pairs_as_open3d(template_2000, amplitude):
    t = template_2000
    V = t.V + amplitude * np.random.default_rng(0).standard_normal(t.V.shape)
    ours = self_intersecting_pairs(V, t.F)
    assert {tuple(p) for p in ours} == _open3d_pairs(V, t.F)
    assert self_intersections(V, t.F) == ours.shape[0]
    assert (amplitude >= 1.5) == (ours.shape[0] > 0)


def test_an_endocardium_pushed_through_the_epicardium(template_2000):
    t = template_2000
    V = t.V.copy()
    endo = np.flatnonzero(t.vertex_regions == REGION_ENDO)
    V[endo[:40]] *= np.array([1.6, 1.6, 1.0])  # part of the inner wall out through the outer one
    pairs = self_intersecting_pairs(V, t.F)
    assert pairs.shape[0] > 0 and {tuple(p) for p in pairs} == _open3d_pairs(V, t.F)
    assert np.all(pairs[:, 0] < pairs[:, 1])


def test_two_crossing_triangles_and_a_shared_vertex():
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -1], [0.2, 0.2, 1], [0.3, 0.4, 1]], float)
    assert self_intersecting_pairs(V, np.array([[0, 1, 2], [3, 4, 5]])).tolist() == [[0, 1]]
    # sharing a vertex: neighbours, not counted (as Open3D)
    assert self_intersecting_pairs(V, np.array([[0, 1, 2], [0, 4, 5]])).shape == (0, 2)
    assert self_intersecting_pairs(V, np.array([[0, 1, 2]])).shape == (0, 2)
