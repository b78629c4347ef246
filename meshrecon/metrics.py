"""Agreement of a mesh with label volumes."""

from __future__ import annotations

import numpy as np

from ._validate import as_mesh
from .io.volumes import LabelVolume
from .rasterize import inside_mask

__all__ = ["mesh_dice"]


def mesh_dice(V, F, volume: LabelVolume, label: int, margin_mm: float = 5.0) -> float:
    """3-D Dice of the inside of a closed mesh against ``volume == label`` at voxel centres.

    Inside/outside is the generalized winding number at each voxel centre (world mm).
    Only voxels within ``margin_mm`` of the bounding box of the mesh and the label are
    tested (the others are outside both).
    """
    V, F = as_mesh(V, F)
    target = volume.mask(label)
    P = volume.voxel_centres()
    y = target.reshape(-1)
    lo = np.minimum(V.min(axis=0), P[y].min(axis=0)) - margin_mm
    hi = np.maximum(V.max(axis=0), P[y].max(axis=0)) + margin_mm
    near = np.all((P >= lo) & (P <= hi), axis=1)
    inside = np.zeros(y.shape, bool)
    inside[near] = inside_mask(V, F, P[near])
    return float(2.0 * np.sum(inside & y) / (inside.sum() + y.sum()))
