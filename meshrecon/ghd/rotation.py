"""Rotations from (not necessarily unit) quaternions, with the VJP to the quaternion.

Quaternions are ``q = (w, x, y, z)``. The rotation is that of ``q / |q|``, so an
optimiser may move ``q`` freely (any non-zero ``q`` is valid) and the gradient is
tangent to the unit sphere.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_finite_array

__all__ = [
    "rotation_matrix",
    "rotation_matrix_vjp",
    "quaternion_from_matrix",
    "quaternion_from_axis_angle",
    "IDENTITY_QUATERNION",
]

IDENTITY_QUATERNION = np.array([1.0, 0.0, 0.0, 0.0])


def _unit_quaternion(q) -> tuple[np.ndarray, float]:
    q = as_finite_array(q, "q", shape=(4,))
    r = float(np.linalg.norm(q))
    if r < 1e-12:
        raise ValueError(f"q: expected a non-zero quaternion, got norm {r:.3g}")
    return q / r, r


def _matrix_of_unit(u: np.ndarray) -> np.ndarray:
    w, x, y, z = u
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _matrix_derivatives(u: np.ndarray) -> np.ndarray:
    """``D[k] = dR / du_k`` for the unit-quaternion formula, ``(4, 3, 3)``."""
    w, x, y, z = u
    return 2.0 * np.array(
        [
            [[0, -z, y], [z, 0, -x], [-y, x, 0]],
            [[0, y, z], [y, -2 * x, -w], [z, w, -2 * x]],
            [[-2 * y, x, w], [x, 0, z], [-w, z, -2 * y]],
            [[-2 * z, -w, x], [w, -2 * z, y], [x, y, 0]],
        ]
    )


def rotation_matrix(q) -> np.ndarray:
    """The ``(3, 3)`` rotation of the quaternion ``q / |q|``."""
    u, _ = _unit_quaternion(q)
    return _matrix_of_unit(u)


def rotation_matrix_vjp(q, G) -> np.ndarray:
    """Gradient with respect to ``q`` of ``<G, rotation_matrix(q)>`` (Frobenius), ``(4,)``.

    Notes
    -----
    With ``u = q / |q|``: ``d/du_k = <G, dR/du_k>`` and
    ``d/dq = (I - u u^T) (d/du) / |q|``.
    """
    u, r = _unit_quaternion(q)
    G = as_finite_array(G, "G", shape=(3, 3))
    gu = np.einsum("kab,ab->k", _matrix_derivatives(u), G)
    return (gu - u * (u @ gu)) / r


def quaternion_from_axis_angle(axis, angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` radians about ``axis``."""
    a = as_finite_array(axis, "axis", shape=(3,))
    n = float(np.linalg.norm(a))
    if n == 0:
        raise ValueError("axis: expected a non-zero vector")
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * a / n])


def quaternion_from_matrix(R) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of a rotation matrix (Shepperd's method)."""
    R = as_finite_array(R, "R", shape=(3, 3))
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise ValueError("R: expected a proper rotation matrix (orthonormal, determinant +1)")
    t = np.trace(R)
    cands = np.array([t, R[0, 0], R[1, 1], R[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        w = 0.5 * np.sqrt(1 + t)
        q = np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1
        a = i - 1
        b, c = j - 1, k - 1
        s = 0.5 * np.sqrt(1 + R[a, a] - R[b, b] - R[c, c])
        q = np.empty(4)
        q[i] = s
        q[0] = (R[c, b] - R[b, c]) / (4 * s)
        q[j] = (R[b, a] + R[a, b]) / (4 * s)
        q[k] = (R[c, a] + R[a, c]) / (4 * s)
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q
