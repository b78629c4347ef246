"""The paper's quadratures of the Gauss integral (the generalized winding number): the dipoles at the
vertices (with their Voronoi areas) or at the faces, their exact or tree-coded sums, and the winding
number itself (libigl, no gradient).
"""

from __future__ import annotations

from dataclasses import dataclass

import igl
import numpy as np

from .._validate import as_choice
from .dipoles import DEFAULT_EPS, DEFAULT_THETA, dipole_plan
from ..geometry import (
    face_area_vectors,
    face_area_vectors_vjp,
    face_centroids,
    face_centroids_vjp,
    mixed_voronoi_areas,
    mixed_voronoi_areas_vjp,
    barycentric_areas,
    barycentric_areas_vjp,
    vertex_normals,
    vertex_normals_vjp,
)
from .occupancy_model import OccupancyModel, check_strategy, pullback

__all__ = ["DipoleQuadrature", "VertexQuadrature", "FaceQuadrature", "WindingNumber"]


@dataclass(frozen=True)
class DipoleQuadrature(OccupancyModel):
    """What both quadratures share: how their dipole sum is evaluated.

    Parameters
    ----------
    method : {"auto", "dense", "compiled", "fmm", "tree"}
        Evaluation strategy of the dipole sum (see :mod:`meshrecon.dvs.dipoles`).
    eps : float
        FMM precision.
    theta : float
        Opening angle of the tree code (:mod:`meshrecon.dvs.tree`).
    core : float
        Core radius of the kernel in mm (0: the paper's Gauss kernel).
    """

    method: str = "auto"
    eps: float = DEFAULT_EPS
    theta: float = DEFAULT_THETA
    core: float = 0.0

    def __post_init__(self):
        check_strategy(self)


@dataclass(frozen=True)
class VertexQuadrature(DipoleQuadrature):
    """Paper eq. 3: dipoles ``A*_v n_v`` at the vertices.

    Parameters
    ----------
    areas : {"voronoi", "barycentric"}
        Dual areas ``A*_v``: mixed Voronoi (Meyer et al. 2003, the paper's choice) or a
        third of the incident face areas.
    method, eps, theta, core
        As :class:`DipoleQuadrature`.
    """

    areas: str = "voronoi"
    name = "vertex"

    def __post_init__(self):
        as_choice(self.areas, "areas", ("voronoi", "barycentric"))
        super().__post_init__()

    def trusted_forward(self, V, F, P):
        area, area_vjp = (
            (mixed_voronoi_areas, mixed_voronoi_areas_vjp)
            if self.areas == "voronoi"
            else (barycentric_areas, barycentric_areas_vjp)
        )
        n = vertex_normals(V, F)
        A = area(V, F)
        M = n * A[:, None]
        plan = dipole_plan(V, P, self.method, self.eps, self.theta, self.core)  # one tree for the forward and pull-backs
        o = plan.forward(V, M, P)

        def dV(g):
            gX, gM = plan.vjp(V, M, P, g)
            # M = n * A: dn = A gM, dA = <n, gM>
            return gX + vertex_normals_vjp(V, F, gM * A[:, None]) + area_vjp(V, F, np.sum(gM * n, axis=1))

        return o, pullback(dV, lambda g: plan.points_vjp(V, M, P, g), P.shape[0])


@dataclass(frozen=True)
class FaceQuadrature(DipoleQuadrature):
    """Paper eq. 4: dipoles ``N_f = A_f n_f`` (face area vectors) at the face centroids.

    Parameters as :class:`DipoleQuadrature`.
    """

    name = "face"

    def trusted_forward(self, V, F, P):
        X = face_centroids(V, F)
        M = face_area_vectors(V, F)
        plan = dipole_plan(X, P, self.method, self.eps, self.theta, self.core)
        o = plan.forward(X, M, P)

        def dV(g):
            gX, gM = plan.vjp(X, M, P, g)
            return face_centroids_vjp(V, F, gX) + face_area_vectors_vjp(V, F, gM)

        return o, pullback(dV, lambda g: plan.points_vjp(X, M, P, g), P.shape[0])


@dataclass(frozen=True)
class WindingNumber(OccupancyModel):
    """libigl's generalized winding number; gradient zero (see the module notes).

    Parameters
    ----------
    fast : bool
        ``igl.fast_winding_number`` (hierarchical, accurate to about 1e-3 near the
        surface, far faster) instead of the exact ``igl.winding_number``.
    """

    fast: bool = True
    name = "winding"

    def trusted_forward(self, V, F, P):
        o = igl.fast_winding_number(V, F, P) if self.fast else igl.winding_number(V, F, P)
        o = np.asarray(o, dtype=np.float64)
        return o, pullback(lambda g: np.zeros_like(V), lambda g: np.zeros_like(P), P.shape[0])
