"""meshrecon: smooth, watertight template meshes from segmentation labels.

Graph Harmonic Deformation (GHD) of a template, fitted to dense or sparse label slices
through a differentiable voxelization, with analytic gradients in NumPy/SciPy.
Units are millimetres in scanner (world) coordinates at every public boundary.
"""

from importlib.metadata import PackageNotFoundError, version as _version

from . import geometry, phantoms, terms, testing
from .ghd import GHDParams, ghd_vertices, ghd_vertices_vjp, project_displacement
from .harmonics import HarmonicBasis, harmonic_basis, laplacian_eigenbasis, load_basis, save_basis
from .io import LabelVolume, Mesh, read_label_volumes, read_labels, read_mesh, write_labels, write_mesh
from .align import AnatomicalFrame, anatomical_frame, initial_pose
from .fit import DEFAULT_STAGES, FitOptions, FitResult, Stage, fit_labels
from .metrics import evaluation_report, label_surface, mesh_dice, mesh_quality, slice_dices, surface_distances
from .baselines import interpolate_mask, marching_cubes_mesh, mask_surface, taubin_smooth
from .clinical import clinical_measures, strains, volumes
from .optimize import Constraint, OptimizeResult, minimize
from .outputs import write_fit_outputs
from .losses import bce_loss, dvs_loss, slice_dice_loss, soft_dice_loss
from .occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature, WindingNumber, sharpen
from .rasterize import inside_mask, mesh_labels
from .sampling import SampleSet, sample_labels
from .slicing import plane_section, slice_contours, slice_occupancy, slice_plane
from .laplacian import (
    cotangent_laplacian,
    inverse_edge_length_laplacian,
    mixed_laplacian,
    symmetric_normalized,
    unweighted_laplacian,
)
from .rotation import quaternion_from_axis_angle, quaternion_from_matrix, rotation_matrix, rotation_matrix_vjp
from .templates import LVShape, Template, cavity_mesh, load_template, lv_template
from .testing import check_gradient, check_vjp
from .topology import MeshReport, mesh_report, oriented_closed_mesh

try:
    __version__ = _version("meshrecon")
except PackageNotFoundError:  # running from a source tree without installation
    __version__ = "0.1.0.dev0"

__all__ = [
    "__version__",
    "geometry",
    "testing",
    "GHDParams",
    "ghd_vertices",
    "ghd_vertices_vjp",
    "project_displacement",
    "HarmonicBasis",
    "harmonic_basis",
    "laplacian_eigenbasis",
    "load_basis",
    "save_basis",
    "LabelVolume",
    "Mesh",
    "read_label_volumes",
    "read_labels",
    "read_mesh",
    "write_labels",
    "write_mesh",
    "cotangent_laplacian",
    "inverse_edge_length_laplacian",
    "mixed_laplacian",
    "symmetric_normalized",
    "unweighted_laplacian",
    "quaternion_from_axis_angle",
    "quaternion_from_matrix",
    "rotation_matrix",
    "rotation_matrix_vjp",
    "AnatomicalFrame",
    "anatomical_frame",
    "initial_pose",
    "DEFAULT_STAGES",
    "FitOptions",
    "FitResult",
    "Stage",
    "fit_labels",
    "mesh_dice",
    "evaluation_report",
    "label_surface",
    "mesh_quality",
    "slice_dices",
    "surface_distances",
    "interpolate_mask",
    "marching_cubes_mesh",
    "mask_surface",
    "taubin_smooth",
    "clinical_measures",
    "strains",
    "volumes",
    "Constraint",
    "OptimizeResult",
    "minimize",
    "write_fit_outputs",
    "phantoms",
    "terms",
    "bce_loss",
    "dvs_loss",
    "slice_dice_loss",
    "soft_dice_loss",
    "FaceQuadrature",
    "SignedDistance",
    "SoftOccupancy",
    "VertexQuadrature",
    "WindingNumber",
    "sharpen",
    "inside_mask",
    "mesh_labels",
    "SampleSet",
    "sample_labels",
    "plane_section",
    "slice_contours",
    "slice_occupancy",
    "slice_plane",
    "cavity_mesh",
    "LVShape",
    "Template",
    "load_template",
    "lv_template",
    "check_gradient",
    "check_vjp",
    "MeshReport",
    "mesh_report",
    "oriented_closed_mesh",
]
