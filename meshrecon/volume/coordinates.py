"""Ventricular coordinates of a tetrahedral LV: transmural and apicobasal Laplace fields, the angle
from the septum, and the AHA segment of every element.

* transmural ``phi``: ``-lap phi = 0``, 0 on the endocardium, 1 on the epicardium, zero flux
  through the base;
* apicobasal ``psi``: 0 at the epicardial apex (the epicardial nodes within
  :data:`APEX_RADIUS_MM` of its lowest point), 1 on the base, zero flux elsewhere (Bayer et al.
  2012's apex-to-base field). Its gradient is the rule's longitudinal direction; as a
  coordinate it is far from linear (it rises steeply near the small apical set and is above 0.8
  over most of the wall), so
* ``height``: the normalised long-axis coordinate, 0 at the epicardial apex and 1 on the base
  plane, is given too (the depth that the AHA rings use);
* circumferential ``theta`` (degrees, -180..180): the angle about the long axis from the septum
  towards the anterior wall, in the fit's canonical frame (long axis +z from apex to base, base
  plane z = 0, septum +x), the frame of the AHA segments of :mod:`meshrecon.cycle.segments`;
* AHA segment per element: of its centroid, by :func:`meshrecon.cycle.segments.aha_of_points` (the rule
  of the cycle's bull's-eye: depth from the base plane to the endocardial apex, angle from the septum).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..cycle.segments import aha_of_points
from .laplace import element_gradients, solve_laplace, stiffness
from .tetmesh import FACET_TAGS, TetMesh

__all__ = ["VentricularCoordinates", "ventricular_coordinates", "APEX_RADIUS_MM", "CanonicalFrame"]

#: Radius of the epicardial node set held at psi = 0 (a single node would make the field singular).
APEX_RADIUS_MM = 3.0


@dataclass
class CanonicalFrame:
    """World mm to the template's canonical frame: ``Y = R^T (X - t) / s`` (the inverse of a fit's pose)."""

    R: np.ndarray
    s: float
    t: np.ndarray

    def __call__(self, X) -> np.ndarray:
        return (np.asarray(X, float) - self.t) @ self.R / self.s

    def direction(self, D) -> np.ndarray:
        """World directions to canonical ones (unit vectors stay unit)."""
        return np.asarray(D, float) @ self.R

    @classmethod
    def of_pose(cls, q, s, t):
        from ..ghd.rotation import rotation_matrix

        return cls(rotation_matrix(np.asarray(q, float)), float(s), np.asarray(t, float))


@dataclass
class VentricularCoordinates:
    """Per node ``transmural``, ``apicobasal``, ``height``, ``circumferential_deg``; per element ``aha`` and the
    gradients."""

    transmural: np.ndarray
    apicobasal: np.ndarray
    height: np.ndarray
    circumferential_deg: np.ndarray
    aha: np.ndarray
    grad_transmural: np.ndarray
    grad_apicobasal: np.ndarray
    apex_nodes: np.ndarray


def ventricular_coordinates(mesh: TetMesh, frame: CanonicalFrame) -> VentricularCoordinates:
    """Transmural, apicobasal and circumferential coordinates of ``mesh``, and AHA segments."""
    X, T = mesh.X, mesh.T
    endo, epi, base = (mesh.facet_nodes(FACET_TAGS[k]) for k in ("endocardium", "epicardium", "base"))
    if not (endo.size and epi.size and base.size):
        raise ValueError("mesh: needs endocardial, epicardial and basal facets (a meshrecon LV fit)")
    K = stiffness(X, T)
    # nodes where the base meets a wall belong to that wall (their Dirichlet value); the base is natural
    phi = solve_laplace(X, T, {0.0: endo, 1.0: np.setdiff1d(epi, endo)}, K=K)
    Y = frame(X)
    lowest = epi[np.argmin(Y[epi, 2])]
    apex = epi[np.linalg.norm(X[epi] - X[lowest], axis=1) <= APEX_RADIUS_MM]
    psi = solve_laplace(X, T, {0.0: apex, 1.0: np.setdiff1d(base, apex)}, K=K)
    theta = np.degrees(np.arctan2(Y[:, 1], Y[:, 0]))
    depth_apex = -Y[endo, 2].min()
    aha = aha_of_points(Y[T].mean(axis=1), depth_apex)
    height = np.clip(1.0 - Y[:, 2] / Y[lowest, 2], 0.0, 1.0)
    return VentricularCoordinates(transmural=phi, apicobasal=psi, height=height, circumferential_deg=theta, aha=aha,
                                  grad_transmural=_filled_gradients(X, T, phi),
                                  grad_apicobasal=_filled_gradients(X, T, psi), apex_nodes=apex)


def _filled_gradients(X, T, u) -> np.ndarray:
    """Element gradients of ``u``; where one vanishes (every node of the element on the same
    Dirichlet set: a tetrahedron with its four nodes on the surface), its nodes' volume-weighted
    mean gradient instead, so every element has a direction."""
    from .tetmesh import tet_volumes

    g = element_gradients(X, T, u)
    norm = np.linalg.norm(g, axis=1)
    flat = norm <= 1e-9 * np.median(norm)
    if flat.any():
        w = tet_volumes(X, T)
        nodal = np.zeros((X.shape[0], 3))
        weight = np.zeros(X.shape[0])
        for k in range(4):
            np.add.at(nodal, T[:, k], w[:, None] * g)
            np.add.at(weight, T[:, k], w)
        nodal /= np.maximum(weight, 1e-300)[:, None]
        g[flat] = nodal[T[flat]].mean(axis=1)
    return g
