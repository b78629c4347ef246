"""A label volume in memory: its integer labels and the voxel-to-world affine in millimetres.

Every volume carries a 4x4 affine mapping voxel indices ``(i, j, k, 1)`` to scanner (world)
coordinates in mm, so volumes from several files (a short-axis stack and long-axis slices) live
in one world frame. Any affine is accepted: oblique, with a negative determinant (a left-handed
voxel grid), anisotropic.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .._validate import as_finite_array, as_points

__all__ = ["label_values_text", "LabelVolume"]


def label_values_text(values) -> str:
    vals = [int(v) for v in values]
    return ", ".join(str(v) for v in vals) if vals else "(none)"


@dataclass(frozen=True)
class LabelVolume:
    """An integer label volume and its voxel-to-world (mm) affine.

    Attributes
    ----------
    labels : (I, J, K) int ndarray
    affine : (4, 4) float ndarray
        ``world_mm = affine @ [i, j, k, 1]``.
    path : str
        Source file ("" for arrays made in memory).
    affine_source : str
        ``"sform"``, ``"qform"`` or ``"pixdim"`` (NIfTI), ``"given"`` (``.npy``).
    notes : tuple of str
        Anything done to the data on reading (rounding, unit conversion, squeezing).
    xform_codes : (int, int)
        The NIfTI ``(sform_code, qform_code)`` of the source file (``(0, 0)``: no orientation),
        kept when a modified copy is written; ``(1, 1)`` (scanner) for volumes made in memory.

    The label array is treated as immutable (make a new volume to change it): what is found
    in it (:meth:`indices_of`, :meth:`points_of`) is kept.
    """

    labels: np.ndarray
    affine: np.ndarray
    path: str = ""
    affine_source: str = "given"
    notes: tuple = field(default_factory=tuple)
    xform_codes: tuple = (1, 1)
    _found: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def name(self) -> str:
        return os.path.basename(self.path) if self.path else "labels"

    @property
    def shape(self) -> tuple:
        return tuple(self.labels.shape)

    @property
    def spacing(self) -> np.ndarray:
        """Voxel size along each index axis, mm."""
        return np.linalg.norm(self.affine[:3, :3], axis=0)

    @property
    def values(self) -> np.ndarray:
        """Label values present, ascending."""
        lab = self.labels
        if lab.dtype.itemsize > 2 or lab.size <= 4096:
            return np.unique(lab)
        # small integer types: a histogram slab by slab instead of a sort of the whole grid
        lo = int(np.iinfo(lab.dtype).min)
        counts = np.zeros(int(np.iinfo(lab.dtype).max) - lo + 1, np.int64)
        for block in self._slabs():
            counts += np.bincount(block.reshape(-1).astype(np.intp) - lo, minlength=counts.size)
        return (np.flatnonzero(counts) + lo).astype(lab.dtype)

    def _slabs(self, voxels: int = 1 << 22):
        """The label array in slabs along axis 0 of about ``voxels`` voxels (views)."""
        lab = self.labels
        step = max(1, voxels // max(1, lab.shape[1] * lab.shape[2]))
        for i0 in range(0, lab.shape[0], step):
            yield lab[i0 : i0 + step]

    def indices_of(self, values) -> np.ndarray:
        """``(N, 3)`` int64 voxel indices (C order) whose label is one of ``values``.

        Works slab by slab, so memory is O(N + one slab) rather than a mask of the grid. The
        result is kept (read-only): the checks, the frame and the sampling of a fit all ask
        for the same labels, and the grid is passed over once per set of values.
        """
        vals = np.atleast_1d(np.asarray(values, dtype=np.int64))
        key = tuple(sorted(set(vals.tolist())))
        if key in self._found:
            return self._found[key]
        out, i0 = [], 0
        for block in self._slabs():
            hit = block == vals[0] if vals.size == 1 else np.isin(block, vals)
            ijk = np.argwhere(hit)
            if ijk.size:
                ijk[:, 0] += i0
                out.append(ijk)
            i0 += block.shape[0]
        found = np.concatenate(out).astype(np.int64) if out else np.zeros((0, 3), np.int64)
        found.setflags(write=False)
        self._found[key] = found
        return found

    def points_of(self, values) -> np.ndarray:
        """``(N, 3)`` world mm of the voxels whose label is one of ``values``, in :meth:`indices_of`'s order.

        Kept (read-only) like the indices: the frame, the checks, the shift model, the base plane and
        the plane crossings of a fit all read the same labels' points, computed once per volume.
        """
        vals = np.atleast_1d(np.asarray(values, dtype=np.int64))
        key = ("world",) + tuple(sorted(set(vals.tolist())))
        if key not in self._found:
            W = self.voxel_to_world(self.indices_of(vals).astype(np.float64))
            W.setflags(write=False)
            self._found[key] = W
        return self._found[key]

    def mask(self, value: int) -> np.ndarray:
        """Boolean mask of ``value``; ``ValueError`` listing the values present if absent."""
        m = self.labels == int(value)
        if not m.any():
            raise ValueError(
                f"{self.name}: label value {int(value)} not present; values found: {label_values_text(self.values)}"
            )
        return m

    def voxel_to_world(self, ijk) -> np.ndarray:
        """World mm of (possibly fractional) voxel indices ``(N, 3)``."""
        ijk = as_finite_array(ijk, "ijk", shape=(None, 3))
        return ijk @ self.affine[:3, :3].T + self.affine[:3, 3]

    def world_to_voxel(self, P) -> np.ndarray:
        """Fractional voxel indices of world points ``(N, 3)``."""
        P = as_points(P, allow_empty=True)
        inv = np.linalg.inv(self.affine)
        return P @ inv[:3, :3].T + inv[:3, 3]

    def voxel_centres(self, mask: np.ndarray | None = None) -> np.ndarray:
        """World mm of the centres of the voxels in ``mask`` (all voxels if None), C order."""
        if mask is None:
            ijk = np.indices(self.shape).reshape(3, -1).T
        else:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != self.shape:
                raise ValueError(f"mask: expected shape {self.shape}, got {mask.shape}")
            ijk = np.argwhere(mask)
        return self.voxel_to_world(ijk.astype(np.float64))

    def world_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned world bounding box (mm) of the voxel centres."""
        corners = np.array(np.meshgrid(*[[0, s - 1] for s in self.shape], indexing="ij")).reshape(3, -1).T
        W = self.voxel_to_world(corners.astype(float))
        return W.min(axis=0), W.max(axis=0)
