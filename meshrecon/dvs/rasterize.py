"""Label volumes from meshes: exact inside/outside at voxel centres (world mm)."""

from __future__ import annotations

import igl
import numpy as np

from .._validate import as_finite_array, as_mesh
from ..io.volumes import LabelVolume
from .closest import signed_closest_points

__all__ = ["inside_mask", "mesh_labels"]


def inside_mask(V, F, P, fast: bool = True, closed: bool = False) -> np.ndarray:
    """Points inside a closed mesh: generalized winding number above 1/2.

    ``fast`` uses libigl's hierarchical ``fast_winding_number`` (exact to about 1e-3,
    far from the decision level 1/2 except within round-off of the surface). ``closed``:
    the caller knows the mesh is closed, oriented and manifold (a template's fit), and the
    side is the angle-weighted pseudonormal's at the closest feature (one AABB search, half
    the time; the same answer on such a mesh).
    """
    V, F = as_mesh(V, F)
    P = as_finite_array(P, "P", shape=(None, 3))
    if P.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    if closed:
        return signed_closest_points(P, V, F)[1]
    w = igl.fast_winding_number(V, F, P) if fast else igl.winding_number(V, F, P)
    return np.asarray(w) > 0.5


def mesh_labels(meshes, affine, shape, background: int = 0) -> LabelVolume:
    """Rasterize closed meshes into one label volume with the given voxel-to-world affine.

    Parameters
    ----------
    meshes : sequence of (V, F, value)
        Later meshes overwrite earlier ones where they overlap (paint the outer surface
        first, then what lies inside it).
    affine : (4, 4) float ndarray
    shape : (3,) int
    background : int
    """
    shape = tuple(int(s) for s in shape)
    if len(shape) != 3 or min(shape) < 1:
        raise ValueError(f"shape: expected three positive sizes, got {shape}")
    lab = np.full(shape, int(background), dtype=np.int64)
    vol = LabelVolume(labels=lab, affine=np.asarray(affine, dtype=float))
    P = vol.voxel_centres()
    flat = lab.reshape(-1)
    for V, F, value in meshes:
        flat[inside_mask(V, F, P)] = int(value)
    return LabelVolume(labels=flat.reshape(shape), affine=vol.affine)
