"""Graph Harmonic Deformation: mesh Laplacians, the harmonic basis, the GHD map and rotations.

``laplacian`` (cotangent, inverse-edge-length, unweighted, mixed), ``harmonics`` (the
low-frequency eigenbasis), ``model`` (``V = s R(q) (V0 + U Phi) + t`` and its VJP),
``rotation`` (quaternions and their VJP).
"""

from .harmonics import DEFAULT_WAVE_NUMBER, HarmonicBasis, harmonic_basis, laplacian_eigenbasis, load_basis, save_basis
from .laplacian import (
    DEFAULT_LAMBDA_NORM,
    DEFAULT_LAMBDA_UNW,
    cotangent_laplacian,
    inverse_edge_length_laplacian,
    mixed_laplacian,
    symmetric_normalized,
    unweighted_laplacian,
)
from .model import GHDParams, ghd_vertices, ghd_vertices_vjp, project_displacement
from .rotation import (
    IDENTITY_QUATERNION,
    quaternion_from_axis_angle,
    quaternion_from_matrix,
    rotation_matrix,
    rotation_matrix_vjp,
)

__all__ = [
    "DEFAULT_WAVE_NUMBER", "HarmonicBasis", "harmonic_basis", "laplacian_eigenbasis", "load_basis", "save_basis",
    "DEFAULT_LAMBDA_NORM", "DEFAULT_LAMBDA_UNW", "cotangent_laplacian", "inverse_edge_length_laplacian",
    "mixed_laplacian", "symmetric_normalized", "unweighted_laplacian",
    "GHDParams", "ghd_vertices", "ghd_vertices_vjp", "project_displacement",
    "IDENTITY_QUATERNION", "quaternion_from_axis_angle", "quaternion_from_matrix", "rotation_matrix",
    "rotation_matrix_vjp",
]
