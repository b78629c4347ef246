"""Fitting: validated inputs, one template precompute, parameter blocks, terms, the assembled
objective, the optimiser adapter and the coarse-to-fine stages.

data (label volumes) -> samples (:mod:`meshrecon.dvs.sampling`) -> blocks
(:mod:`.blocks`: pose, modes, the basal rim (:mod:`.base_plane`), vertices, slice shifts) -> terms (:mod:`.terms`: data,
thickness, cavity volume, quality, priors; which apply in a stage: :mod:`.stages`) -> :class:`.objective.Objective` (the chain rule, in
one place) -> the optimiser (:mod:`.optimize`: nlopt L-BFGS / MMA, scipy) -> outputs
(:mod:`meshrecon.outputs`).

Derivative vocabulary, everywhere: maps have ``f(x)`` and ``f_vjp(x, cotangent)`` (or,
where the forward is costly, ``forward(x) -> (y, vjp)``: an occupancy's ``vjp(g)`` is the
vertices' cotangent and ``vjp.to_points(g)`` the points'); scalar functions return
``value, grad``; blocks ``forward(x, input) -> output`` and ``pullback(x, input, G) -> (g_x,
G_input)``; terms (the cycle's coupling terms too) return ``value, {name: cotangent}``;
constraints are ``c(x) <= 0``.
"""

from . import terms
from .align import AnatomicalFrame, anatomical_frame, initial_pose
from .base_plane import BasePlane
from .blocks import BaseBlock, ModesBlock, PoseBlock, ShiftsBlock, VerticesBlock
from .fit import fit_labels
from .mesh_fit import fit_mesh, mesh_fit_objective
from .objective import Objective
from .optimize import Constraint, OptimizeResult, minimize
from .options import DEFAULT_STAGES, MODELS, OCCUPANCIES, PRESETS, SHIFT_MODES, FitOptions, Stage
from .precompute import TemplatePre, template_precompute
from .stages import occupancy_model, stage_objective
from .result import FitResult

__all__ = [
    "terms", "AnatomicalFrame", "anatomical_frame", "initial_pose",
    "BasePlane", "BaseBlock", "ModesBlock", "PoseBlock", "ShiftsBlock", "VerticesBlock",
    "fit_labels", "occupancy_model", "stage_objective", "fit_mesh", "mesh_fit_objective", "Objective",
    "Constraint", "OptimizeResult", "minimize",
    "DEFAULT_STAGES", "MODELS", "OCCUPANCIES", "PRESETS", "SHIFT_MODES", "FitOptions", "Stage",
    "TemplatePre", "template_precompute", "FitResult",
]
