"""Simulation-ready volumetric meshes of a fit: tetrahedra (gmsh), tagged boundaries, ventricular
coordinates (Laplace problems, scikit-fem), rule-based fibres (LDRB), VTU/XDMF/openCARP files."""

from .build import (CycleVolumeResult, VolumeResult, is_cycle_folder, volume_from_fit, volume_from_surface,
                    volume_of_cycle, write_volume_outputs)
from .coordinates import CanonicalFrame, VentricularCoordinates, ventricular_coordinates
from .export import FORMATS, write_volume
from .fibres import Fibres, helix_angles, ldrb_fibres, local_frames
from .laplace import element_gradients, solve_laplace, stiffness
from .motion import MovingTetMesh, deformation_gradients, move_with_surface, push_forward
from .tetmesh import FACET_TAGS, TetMesh, tet_quality, tetrahedralize

__all__ = ["VolumeResult", "CycleVolumeResult", "is_cycle_folder", "volume_from_fit", "volume_from_surface",
           "volume_of_cycle", "write_volume_outputs", "MovingTetMesh", "deformation_gradients", "move_with_surface",
           "push_forward", "CanonicalFrame",
           "VentricularCoordinates", "ventricular_coordinates", "FORMATS", "write_volume", "Fibres", "helix_angles",
           "ldrb_fibres", "local_frames", "element_gradients", "solve_laplace", "stiffness", "FACET_TAGS", "TetMesh",
           "tet_quality", "tetrahedralize"]
