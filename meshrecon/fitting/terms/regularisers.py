"""Regularisers of free vertices (the vertex-wise baseline) and the Chamfer term of mesh-to-mesh fits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..._validate import as_finite_array, as_mesh
from ...dvs.closest import closest_points, scatter_barycentric
from ...geometry import edge_lengths, edge_lengths_vjp, mesh_edges
from ...ghd.laplacian import unweighted_laplacian

__all__ = ["chamfer_term", "laplacian_term", "edge_term", "SmoothnessTerm"]


def chamfer_term(V, F, target_points, target_V, target_F):
    """Symmetric squared Chamfer distance (paper eq. 12) between the mesh and a target.

    ``mean_v d(v, target)^2 + mean_y d(y, mesh)^2`` with ``v`` the mesh vertices and
    ``y`` points sampled on the target (``target_points``). Distances to surfaces use
    libigl's AABB closest points; gradients follow the envelope theorem.
    """
    V, F = as_mesh(V, F)
    Y = as_finite_array(target_points, "target_points", shape=(None, 3))
    TV, TF = as_mesh(target_V, target_F, "target_V", "target_F")
    to_target = closest_points(V, TV, TF)
    g = 2.0 * (V - to_target.points) / V.shape[0]
    to_mesh = closest_points(Y, V, F)
    g += scatter_barycentric(to_mesh, -2.0 * (Y - to_mesh.points) / Y.shape[0], V.shape[0])  # d |y - c|^2 / dc
    return float(np.mean(to_target.distance**2) + np.mean(to_mesh.distance**2)), g


def laplacian_term(V, F, V0=None, weight: float = 1.0, L=None):
    """``weight * |L (V - V0)|^2 / n`` with the unweighted graph Laplacian: smoothness of a
    displacement field (the vertex-wise baseline's regulariser). ``L`` is that Laplacian
    if already built (a fit builds it once)."""
    V, F = as_mesh(V, F)
    D = V if V0 is None else V - as_finite_array(V0, "V0", shape=V.shape)
    L = unweighted_laplacian(F, V.shape[0]) if L is None else L
    LD = L @ D
    n = V.shape[0]
    return float(weight * np.sum(LD * LD) / n), (2.0 * weight / n) * (L.T @ LD)


def edge_term(V, F, rest_lengths, weight: float = 1.0):
    """``weight * mean(((l - l0) / l0)^2)`` over the mesh edges."""
    V, F = as_mesh(V, F)
    l0 = as_finite_array(rest_lengths, "rest_lengths", shape=(mesh_edges(F, V.shape[0]).shape[0],))
    ell = edge_lengths(V, F)
    r = (ell - l0) / l0
    k = ell.size
    return float(weight * np.mean(r * r)), edge_lengths_vjp(V, F, 2.0 * weight * r / (l0 * k))


@dataclass(frozen=True)
class SmoothnessTerm:
    """Laplacian smoothness of the displacement from ``V0`` (the Coord baseline's regulariser)."""

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
    V0: np.ndarray
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = laplacian_term(state["V"], self.pre.F, self.V0, weight=self.weight, L=self.pre.laplacian)
        return v, {"V": g}


def smoothness_terms(ctx):
    """The Laplacian smoothness of the vertex-wise model's displacement (its stages only)."""
    if ctx.vertices is None:
        return [], []
    return [SmoothnessTerm(ctx.pre, ctx.vertices.V.copy(), ctx.options.smooth_weight)], []
