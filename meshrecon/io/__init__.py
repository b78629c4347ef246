"""Input and output: meshes (PLY, OBJ, OFF, STL) and label volumes (NIfTI, ``.npy``)."""

from .atomic import atomic_path
from .meshes import MESH_FORMATS, Mesh, read_mesh, write_mesh
from .volumes import LabelVolume, read_label_volumes, read_labels, write_labels

__all__ = [
    "atomic_path",
    "MESH_FORMATS",
    "Mesh",
    "read_mesh",
    "write_mesh",
    "LabelVolume",
    "read_labels",
    "read_label_volumes",
    "write_labels",
]
