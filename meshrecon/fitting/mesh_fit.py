"""Mesh-to-mesh fitting with the symmetric Chamfer loss (paper section 4.1, Table 1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry import surface_points
from ..ghd.model import similarity
from ..ghd.rotation import IDENTITY_QUATERNION
from ..lv.template import Template
from .blocks import ModesBlock, PoseBlock, VerticesBlock
from .objective import Objective
from .optimize import minimize
from .precompute import template_precompute
from .terms import SmoothnessTerm, chamfer_term

__all__ = ["ChamferTerm", "fit_mesh", "mesh_fit_objective"]


@dataclass(frozen=True)
class ChamferTerm:
    """:func:`meshrecon.fitting.terms.chamfer_term` of the vertices against a target surface."""

    F: np.ndarray
    target_points: np.ndarray
    target_V: np.ndarray
    target_F: np.ndarray
    reads = ("V",)

    def __call__(self, state):
        v, g = chamfer_term(state["V"], self.F, self.target_points, self.target_V, self.target_F)
        return v, {"V": g}


def mesh_fit_objective(template: Template, target_V, target_F, n_modes: int = 49, n_points: int = 5000,
                       model: str = "ghd", smooth_weight: float = 0.5, seed: int = 0, pose=None) -> Objective:
    """The objective :func:`fit_mesh` minimises (built here so tests can check it whole)."""
    TV, TF = np.asarray(target_V, float), np.asarray(target_F, np.int64)
    Y = surface_points(TV, TF, n_points, seed)
    q, s, t = pose if pose is not None else (IDENTITY_QUATERNION.copy(), 1.0, np.zeros(3))
    pre = template_precompute(template, n_modes)
    pose_block = PoseBlock(q, s, t, 1.0, free=False)
    chamfer = ChamferTerm(template.F, Y, TV, TF)
    if model == "coord":
        V0 = similarity(template.V, q, s, t)
        return Objective(VerticesBlock(V0), None, [chamfer, SmoothnessTerm(pre, V0, smooth_weight)])
    modes = ModesBlock(pre.basis, np.zeros((pre.basis.n_modes, 3)), pre.basis.n_modes)
    return Objective(modes, pose_block, [chamfer])


def fit_mesh(template: Template, target_V, target_F, n_modes: int = 49, n_points: int = 5000, maxeval: int = 150,
             optimizer: str = "lbfgs", model: str = "ghd", smooth_weight: float = 0.5, seed: int = 0, pose=None):
    """Deform ``template`` to a target mesh by the symmetric Chamfer loss.

    GHD coefficients (or vertex positions for ``model="coord"``, with a Laplacian
    regulariser) minimise :func:`meshrecon.fitting.terms.chamfer_term` against
    ``n_points`` seeded samples of the target surface. ``pose`` is an optional fixed
    similarity ``(q, s, t)`` (default: identity).

    Returns
    -------
    V : (n, 3) ndarray
    result : meshrecon.fitting.optimize.OptimizeResult
    """
    objective = mesh_fit_objective(template, target_V, target_F, n_modes, n_points, model, smooth_weight, seed, pose)
    res = minimize(objective, objective.x0(), method=optimizer, maxeval=maxeval, ftol_rel=1e-9)
    return objective.state(res.x)["V"], res
