"""Read and write triangle meshes (PLY, OBJ, OFF, STL), keeping vertex order.

Vertex order is the correspondence between a template and its fits, so no reader here
merges, reorders or drops vertices (STL, which has no vertex indices, is the documented
exception). Writes are atomic: a temporary file in the target folder, then a rename.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_finite_array, as_mesh
from .atomic import atomic_path
from .formats import read_obj, read_off, read_stl, write_obj, write_off, write_stl
from .ply import read_ply, write_ply

__all__ = ["Mesh", "read_mesh", "write_mesh", "MESH_FORMATS"]

_READERS = {".ply": read_ply, ".obj": read_obj, ".off": read_off, ".stl": read_stl}
_WRITERS = {".ply": write_ply, ".obj": write_obj, ".off": write_off, ".stl": write_stl}
MESH_FORMATS = tuple(sorted(_READERS))


@dataclass
class Mesh:
    """A triangle mesh read from a file.

    Attributes
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    vertex_attributes : dict of str to (n,) ndarray
        Extra per-vertex properties (PLY only), e.g. ``region``.
    path : str
    """

    V: np.ndarray
    F: np.ndarray
    vertex_attributes: dict = field(default_factory=dict)
    path: str = ""


def _ext(path: str) -> str:
    ext = os.path.splitext(path)[1].lower()
    if ext not in _READERS:
        raise ValueError(f"{path}: unsupported mesh format {ext or '(none)'!r}; expected one of {', '.join(MESH_FORMATS)}")
    return ext


def read_mesh(path) -> Mesh:
    """Read a triangle mesh; coordinates are returned as stored (mm by convention).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        Unknown format, malformed or truncated file, non-triangle faces, non-finite
        coordinates, indices out of range, or a mesh without faces.
    """
    path = os.fspath(path)
    ext = _ext(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: no such mesh file")
    try:
        V, F, attrs = _READERS[ext](path)
    except (ValueError, FileNotFoundError):
        raise
    except Exception as exc:  # struct/unicode/np errors from a corrupt file
        raise ValueError(f"{path}: unreadable {ext[1:].upper()} file ({type(exc).__name__}: {exc})") from exc
    V, F = as_mesh(V, F, f"{path}: vertices", f"{path}: faces")
    for k, a in attrs.items():
        if a.shape != (V.shape[0],):
            raise ValueError(f"{path}: vertex property {k!r} has shape {a.shape}, expected ({V.shape[0]},)")
    return Mesh(V=V, F=F, vertex_attributes=attrs, path=path)


def write_mesh(path, V, F, vertex_attributes: dict | None = None, force: bool = True) -> None:
    """Write a triangle mesh; the format follows the extension.

    Parameters
    ----------
    path : str or os.PathLike
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    vertex_attributes : dict of str to (n,) array, optional
        Stored as extra vertex properties in PLY; other formats cannot hold them and
        refuse rather than drop them silently.
    force : bool
        Overwrite an existing file.
    """
    path = os.fspath(path)
    ext = _ext(path)
    V, F = as_mesh(V, F)
    attrs = {}
    for k, a in (vertex_attributes or {}).items():
        arr = np.asarray(a)
        if not k.isidentifier():
            raise ValueError(f"vertex_attributes: name {k!r} is not a valid property name")
        if arr.shape != (V.shape[0],):
            raise ValueError(f"vertex_attributes[{k!r}]: expected shape ({V.shape[0]},), got {arr.shape}")
        attrs[k] = arr if np.issubdtype(arr.dtype, np.integer) else as_finite_array(arr, f"vertex_attributes[{k!r}]")
    if attrs and ext != ".ply":
        raise ValueError(f"{path}: {ext[1:].upper()} cannot store vertex attributes {sorted(attrs)}; use .ply")
    with atomic_path(path, force=force) as tmp:
        _WRITERS[ext](tmp, V, F, attrs) if ext == ".ply" else _WRITERS[ext](tmp, V, F)
