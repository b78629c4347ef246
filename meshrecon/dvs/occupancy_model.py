"""What every occupancy model shares: its inputs checked once, a warning for an open mesh, the
pull-back of ``(dV, dP)`` to the vertices and, when the points vary, to the points.
"""

from __future__ import annotations

import warnings

import numpy as np

from .._validate import as_finite_array, as_mesh, as_points, as_positive_float
from .dipoles import check_core, check_method
from ..geometry.topology import mesh_report

__all__ = ["OccupancyModel", "OccupancyVJP", "checked_inputs", "warn_if_open", "pullback", "check_strategy"]


def checked_inputs(V, F, P):
    V, F = as_mesh(V, F)
    P = as_points(P, "P")
    return V, F, P


def warn_if_open(F: np.ndarray, V: np.ndarray) -> None:
    nb = mesh_report(V, F).n_boundary_edges
    if nb:
        warnings.warn(
            f"mesh has {nb} boundary edges (holes): winding-number occupancies are unreliable near them",
            RuntimeWarning,
            stacklevel=4,
        )


class OccupancyModel:
    """The validating ``forward`` shared by the models; each defines ``trusted_forward``."""

    def forward(self, V, F, P):
        """Occupancies of ``P`` and their VJP closure (see the module notes)."""
        V, F, P = checked_inputs(V, F, P)
        warn_if_open(F, V)
        return self.trusted_forward(V, F, P)


class OccupancyVJP:
    """The pull-back of the occupancies ``o(V, P)`` of ``n_points`` points: ``vjp(g)`` is the ``(n, 3)``
    cotangent of the vertices, ``vjp.to_points(g)`` the ``(N, 3)`` one of the points (what slice shifts
    move); each takes the cotangent ``g`` ``(N,)`` of the occupancies and returns one array."""

    def __init__(self, dV_of, dP_of, n_points: int):
        self._dV, self._dP, self.n_points = dV_of, dP_of, int(n_points)

    def _checked(self, g):
        return as_finite_array(g, "g", shape=(self.n_points,))

    def __call__(self, g) -> np.ndarray:
        return self._dV(self._checked(g))

    def to_points(self, g) -> np.ndarray:
        return self._dP(self._checked(g))


def pullback(dV_of, dP_of, n_points) -> OccupancyVJP:
    """A model's :class:`OccupancyVJP` from its two pull-backs."""
    return OccupancyVJP(dV_of, dP_of, n_points)


def check_strategy(model) -> None:
    """The dipole-sum settings of a quadrature model, checked at construction."""
    from .tree import check_theta

    check_method(model.method)
    as_positive_float(model.eps, "eps")
    check_theta(model.theta)
    if check_core(model.core) > 0 and model.method == "fmm":
        raise ValueError(f"{type(model).__name__}: method='fmm' has no regularised kernel, got core={model.core} mm")
