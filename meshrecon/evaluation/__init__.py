"""Evaluation: Dice, Chamfer, Hausdorff and quality metrics, the baselines, and the comparison table."""

from .baselines import interpolate_mask, marching_cubes_mesh, mask_surface, taubin_smooth
from .metrics import evaluation_report, label_surface, mesh_dice, mesh_quality, slice_dices, surface_distances

__all__ = [
    "interpolate_mask", "marching_cubes_mesh", "mask_surface", "taubin_smooth",
    "evaluation_report", "label_surface", "mesh_dice", "mesh_quality", "slice_dices", "surface_distances",
]
