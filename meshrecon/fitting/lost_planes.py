"""Planes a fit has lost: an input plane that holds wall the fitted mesh does not reach.

The soft Dice pulls the mesh towards labelled pixels only within a few softnesses of its surface.
A stage that moves the mesh away from a whole plane's wall leaves that plane without a pull, and
no later stage brings it back: on the real patient's 6-plane end-diastolic stack the 9-mode
stage dropped the mesh below the top plane for every seed of the point sampling; the later
stages recovered it for seeds 0 and 2-4 and not for seed 1, whose fit ended with the top
plane's Dice 0, 3-D Dice 0.870 (0.878-0.897 for the others) and the cavity 9 % small, every
stage converged, no warning.

:func:`lost_planes` finds such planes after a fit: a plane of a sparse input (a stack or a
single plane) holding at least :data:`LOST_PLANE_SHARE` of the median wall of that input's
planes (an apical plane that grazes the wall may legitimately be missed), of whose wall pixels
fewer than :data:`LOST_PLANE_COVER` lie inside the mesh. :func:`meshrecon.fitting.fit_labels`
then refits with the next seeds of the sampling (at most :data:`LOST_PLANE_RETRIES`), keeps the
fit that loses the least wall, and warns either way.
"""

from __future__ import annotations

import numpy as np

from ..dvs.rasterize import inside_mask
from ..dvs.sampling import slice_axis, sparse_planes

__all__ = ["LOST_PLANE_COVER", "LOST_PLANE_SHARE", "LOST_PLANE_RETRIES", "lost_planes", "missing_wall", "describe_lost"]

#: A plane is lost when less than this share of its wall pixels lies inside the fitted mesh.
LOST_PLANE_COVER = 0.1
#: Only planes holding at least this share of the median wall (pixels) of their input's planes are checked.
LOST_PLANE_SHARE = 0.25
#: Refits (the next seeds of the point sampling) of a fit that lost a plane.
LOST_PLANE_RETRIES = 2


def lost_planes(V, F, volumes, myo: int) -> list[dict]:
    """The planes of ``volumes`` whose wall (label ``myo``) the closed mesh ``(V, F)`` does not reach.

    Returns
    -------
    list of dict
        ``{"input", "slice", "wall_pixels", "covered"}`` per lost plane: the input's index, the plane's
        index along its slice axis, its wall pixels and the share of them inside the mesh.
    """
    out = []
    for i, vol in enumerate(volumes):
        if not sparse_planes(vol):
            continue
        ax = slice_axis(vol)
        M = vol.indices_of(myo)
        if M.shape[0] == 0:
            continue
        ks, counts = np.unique(M[:, ax], return_counts=True)
        inside = inside_mask(V, F, vol.voxel_to_world(M.astype(float)), closed=True)
        floor = LOST_PLANE_SHARE * float(np.median(counts))
        for k, n in zip(ks, counts):
            if n < floor:
                continue
            covered = float(np.mean(inside[M[:, ax] == k]))
            if covered < LOST_PLANE_COVER:
                out.append({"input": i, "slice": int(k), "wall_pixels": int(n), "covered": round(covered, 3)})
    return out


def missing_wall(lost: list) -> float:
    """Wall pixels of the ``lost`` planes outside the mesh (what a refit is ranked by)."""
    return float(sum(d["wall_pixels"] * (1.0 - d["covered"]) for d in lost))


def describe_lost(lost: list, volumes) -> str:
    """``input NAME plane K (N wall pixels, P % covered)``, joined by semicolons."""
    return "; ".join(f"input {volumes[d['input']].name} plane {d['slice']} ({d['wall_pixels']} wall pixels, "
                     f"{100 * d['covered']:.0f} % covered)" for d in lost)
