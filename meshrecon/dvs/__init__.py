"""Differentiable Voxelization and Slicing: from a mesh and labelled points to a loss and its gradient.

``sampling`` (labelled points from label volumes), ``dipoles`` (the Gauss-integral dipole
sums and their adjoints: dense, compiled C, FMM, tree code), ``tree`` (the Barnes-Hut tree
code with second-order expansions and the exact adjoint of that approximation), ``closest`` (closest points on a mesh),
``occupancy`` (the occupancy models and their VJPs), ``losses`` (soft Dice, BCE, per-slice
Dice), ``slicing`` (mesh cross-sections on image planes), ``rasterize`` (exact inside tests).
"""

from .closest import ClosestPoints, closest_on_triangles, closest_points, scatter_barycentric
from .compiled import compiled_available, compiled_info
from .dipoles import dipole_sum, dipole_sum_vjp
from .losses import LOSSES, bce_loss, dvs_loss, slice_dice_loss, soft_dice_loss
from .occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature, WindingNumber, sharpen
from .rasterize import inside_mask, mesh_labels
from .sampling import SampleSet, check_overlap, sample_labels, slice_axis
from .slicing import SlicePlane, plane_section, slice_contours, slice_occupancy, slice_plane

__all__ = [
    "ClosestPoints", "closest_on_triangles", "closest_points", "scatter_barycentric",
    "compiled_available", "compiled_info", "dipole_sum", "dipole_sum_vjp",
    "LOSSES", "bce_loss", "dvs_loss", "slice_dice_loss", "soft_dice_loss",
    "FaceQuadrature", "SignedDistance", "SoftOccupancy", "VertexQuadrature", "WindingNumber", "sharpen",
    "inside_mask", "mesh_labels",
    "SampleSet", "check_overlap", "sample_labels", "slice_axis",
    "SlicePlane", "plane_section", "slice_contours", "slice_occupancy", "slice_plane",
]
