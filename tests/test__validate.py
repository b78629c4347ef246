import numpy as np
import pytest

from meshrecon import _validate as val
from meshrecon import geometry as G


def test_vertices_shape_type_and_finiteness():
    with pytest.raises(ValueError, match=r"V: expected shape \(n, 3\), got shape \(4, 2\)"):
        val.as_vertices(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="V: expected finite values, found 1 NaN/inf entries \\(first at index \\(2, 1\\)\\)"):
        V = np.zeros((4, 3))
        V[2, 1] = np.inf
        val.as_vertices(V)
    with pytest.raises(ValueError, match="at least one vertex"):
        val.as_vertices(np.zeros((0, 3)))
    with pytest.raises(TypeError, match="V: expected a numeric array, got str"):
        val.as_vertices("abc")
    with pytest.raises(TypeError, match="numeric"):
        val.as_vertices(np.array([["a", "b", "c"]]))
    with pytest.raises(TypeError, match="complex"):
        val.as_vertices(np.zeros((2, 3), complex))
    with pytest.raises(TypeError, match="numeric array"):
        val.as_vertices(None)


def test_faces_indices_are_checked_before_libigl():
    with pytest.raises(ValueError, match=r"F: indices must lie in \[0, 3\] for 4 vertices; found -1 in face 1"):
        val.as_faces(np.array([[0, 1, 2], [0, -1, 3]]), 4)
    with pytest.raises(ValueError, match="found 4 in face 0"):
        val.as_faces(np.array([[0, 1, 4]]), 4)
    with pytest.raises(ValueError, match=r"expected shape \(m, 3\)"):
        val.as_faces(np.array([[0, 1, 2, 3]]), 4)
    with pytest.raises(ValueError, match="at least one face"):
        val.as_faces(np.zeros((0, 3), int), 4)
    with pytest.raises(TypeError, match="non-integral"):
        val.as_faces(np.array([[0, 1, 2.5]]), 4)
    with pytest.raises(TypeError, match="integer array"):
        val.as_faces("012", 4)
    with pytest.raises(TypeError, match="integer array"):
        val.as_faces(np.array([["a", "b", "c"]]), 4)
    np.testing.assert_array_equal(val.as_faces(np.array([[0.0, 1.0, 2.0]]), 4), [[0, 1, 2]])


def test_public_geometry_rejects_bad_faces_instead_of_crashing():
    V = np.zeros((3, 3))
    with pytest.raises(ValueError, match="indices must lie in"):
        G.face_areas(V, np.array([[0, 1, 1000000]]))


def test_points_and_scalars():
    with pytest.raises(ValueError, match="P: expected at least one point"):
        val.as_points(np.zeros((0, 3)))
    assert val.as_points(np.zeros((0, 3)), allow_empty=True).shape == (0, 3)
    assert val.as_positive_float(2, "beta") == 2.0
    with pytest.raises(ValueError, match="beta: expected a finite number > 0, got 0.0"):
        val.as_positive_float(0, "beta")
    assert val.as_positive_float(0, "beta", allow_zero=True) == 0.0
    with pytest.raises(ValueError, match=">= 0"):
        val.as_positive_float(-1, "beta", allow_zero=True)
    with pytest.raises(ValueError, match="finite"):
        val.as_positive_float(float("inf"), "beta")
    with pytest.raises(TypeError, match="beta: expected a real number, got str"):
        val.as_positive_float("1", "beta")
    with pytest.raises(TypeError, match="real number"):
        val.as_positive_float(True, "beta")
    assert val.as_int_in_range(5, "k", 1, 10) == 5
    with pytest.raises(ValueError, match=r"k: expected an integer in \[1, 10\], got 11"):
        val.as_int_in_range(11, "k", 1, 10)
    with pytest.raises(ValueError, match=">= 1"):
        val.as_int_in_range(0, "k", 1)
    with pytest.raises(TypeError, match="k: expected an integer"):
        val.as_int_in_range(1.0, "k", 1)
