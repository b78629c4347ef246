import numpy as np
import pytest

import _meshes
from meshrecon import geometry as G


def test_angles_sum_to_pi(smooth_mesh):
    V, F = smooth_mesh
    np.testing.assert_allclose(G.triangle_angles(V, F).sum(axis=1), np.pi, rtol=1e-12)


def test_equilateral_and_right_triangle_angles():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0, 1, 0]])
    th = np.degrees(G.triangle_angles(V, np.array([[0, 1, 2], [0, 1, 3]])))
    np.testing.assert_allclose(th[0], 60.0)
    np.testing.assert_allclose(th[1], [90.0, 45.0, 45.0])


def test_good_angle_ratio_counts_triangles():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0.5, np.sqrt(3) / 2, 0], [0.5, 0.05, 0]])
    F = np.array([[0, 1, 2], [0, 1, 3]])  # equilateral (good) and a sliver (bad)
    assert G.good_angle_ratio(V, F) == 0.5
    assert G.good_angle_ratio(V, F, (0.0, 180.0)) == 1.0


def test_good_angle_ratio_of_icosphere_is_one():
    V, F = _meshes.icosphere(3)
    assert G.good_angle_ratio(V, F) == 1.0


def test_good_angle_ratio_range_is_validated():
    V, F = _meshes.tetrahedron()
    with pytest.raises(ValueError, match="angle_range_deg"):
        G.good_angle_ratio(V, F, (120.0, 30.0))
