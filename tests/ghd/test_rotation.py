import numpy as np
import pytest

from meshrecon.ghd.rotation import (
    quaternion_from_axis_angle,
    quaternion_from_matrix,
    rotation_matrix,
    rotation_matrix_vjp,
)
from meshrecon.testing import check_vjp


def test_rotation_is_proper_and_scale_free(rng):
    for _ in range(10):
        q = rng.standard_normal(4)
        R = rotation_matrix(q)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(rotation_matrix(5.0 * q), R, atol=1e-14)


def test_axis_angle_quarter_turn_about_z():
    R = rotation_matrix(quaternion_from_axis_angle([0, 0, 2.0], np.pi / 2))
    np.testing.assert_allclose(R @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)


def test_matrix_round_trip_including_half_turns(rng):
    qs = [rng.standard_normal(4) for _ in range(20)]
    qs += [np.array([0.0, 1, 0, 0]), np.array([0.0, 0, 1, 0]), np.array([0.0, 0, 0, 1])]
    for q in qs:
        R = rotation_matrix(q)
        np.testing.assert_allclose(rotation_matrix(quaternion_from_matrix(R)), R, atol=1e-12)


@pytest.mark.parametrize("scale", [0.01, 1.0, 100.0])
def test_rotation_vjp(rng, scale):
    q = scale * rng.standard_normal(4)
    rep = check_vjp(rotation_matrix, rotation_matrix_vjp, q, full=True)
    rep.raise_if_failed()


def test_vjp_is_tangent_to_the_unit_sphere(rng):
    q = rng.standard_normal(4)
    assert abs(rotation_matrix_vjp(q, rng.standard_normal((3, 3))) @ q) < 1e-12


def test_bad_quaternion_and_matrix():
    with pytest.raises(ValueError, match="non-zero quaternion"):
        rotation_matrix(np.zeros(4))
    with pytest.raises(ValueError, match=r"q: expected shape \(4\)"):
        rotation_matrix(np.ones(3))
    with pytest.raises(ValueError, match="proper rotation"):
        quaternion_from_matrix(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="non-zero vector"):
        quaternion_from_axis_angle([0, 0, 0], 1.0)
