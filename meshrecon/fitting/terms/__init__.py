"""The terms of a fit, next to their math: one module per concept.

Each module holds the differentiable functions (``value, dV = f(V, ...)``, checked against
finite differences in ``tests/fitting/terms/``), the term classes the objective sums (a term
reads named quantities of the state and returns ``value, {name: cotangent}``, see
:mod:`meshrecon.fitting.objective`) and its entry in :data:`~.registry.STAGE_TERMS`, which
decides where in a fit's stages the term applies.

* :mod:`.data` the soft Dice of the myocardium and of the cavity;
* :mod:`.thickness` the wall's thickness and its minimum (a penalty or an MMA constraint);
* :mod:`.volume` the wall's volume (incompressibility) and the cavity's (bounds);
* :mod:`.quality` the triangles' corner angles;
* :mod:`.rim_guard` the top of the endocardium kept on the wall's side of the basal rim;
* :mod:`.priors` the priors on the modes, the slice shifts, the basal rim and its height;
* :mod:`.regularisers` the vertex-wise baseline's smoothness, edge lengths, Chamfer distance.
"""

from .data import CavityDataTerm, DataTerm, cavity_labels
from .priors import BasePriorTerm, ModePriorTerm, RimHeightTerm, ShiftPriorTerm, plane_height_penalty
from .quality import QUALITY_RANGE_DEG, AngleQualityTerm, angle_quality_penalty
from .registry import STAGE_TERMS, stage_terms
from .rim_guard import GUARD_MARGIN_MM, RimGuardPre, RimGuardTerm, rim_guard_penalty, rim_guard_precompute
from .regularisers import SmoothnessTerm, chamfer_term, edge_term, laplacian_term
from .thickness import (THICKNESS_SOFTNESS_MM, THICKNESS_TEMPERATURE_MM, MinThicknessConstraint, ThicknessPre,
                        ThicknessTerm, closest_thickness, min_thickness_constraint, thickness_penalty,
                        thickness_precompute, wall_thickness)
from .volume import (CavityBoundConstraint, CavityVolumeTerm, IncompressibilityTerm, cavity_volume,
                     cavity_volume_penalty, volume_term)

__all__ = [
    "DataTerm", "CavityDataTerm", "cavity_labels",
    "ThicknessPre", "thickness_precompute", "wall_thickness", "thickness_penalty", "closest_thickness",
    "min_thickness_constraint", "THICKNESS_TEMPERATURE_MM", "THICKNESS_SOFTNESS_MM", "ThicknessTerm",
    "MinThicknessConstraint",
    "volume_term", "cavity_volume", "cavity_volume_penalty", "CavityVolumeTerm", "CavityBoundConstraint",
    "IncompressibilityTerm",
    "QUALITY_RANGE_DEG", "angle_quality_penalty", "AngleQualityTerm",
    "GUARD_MARGIN_MM", "RimGuardPre", "rim_guard_precompute", "rim_guard_penalty", "RimGuardTerm",
    "ModePriorTerm", "ShiftPriorTerm", "BasePriorTerm", "RimHeightTerm", "plane_height_penalty",
    "chamfer_term", "laplacian_term", "edge_term", "SmoothnessTerm",
    "STAGE_TERMS", "stage_terms",
]
