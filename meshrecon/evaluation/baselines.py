"""The methods users would otherwise pick, for the comparison table (paper Table 2).

* Interp+MC: interpolate the sparse label mask to isotropic resolution (shape-based:
  the per-slice signed distance is interpolated linearly between slices), then marching
  cubes (scikit-image). scikit-image returns vertices as array indices and faces wound
  either way: we pad the mask so the surface closes, map the vertices through the
  affine to world mm and orient the faces outward.
* Interp+MC+SM: the same, Taubin-smoothed (Open3D), which shrinks less than Laplacian
  smoothing.
* Coord+DVS: the vertex-wise deformation with the same DVS objective
  (``meshrecon fit --model coord``; see :mod:`meshrecon.fitting.fit`).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from .._validate import as_int_in_range, as_mesh
from ..geometry import enclosed_volume
from ..io.volumes import LabelVolume
from ..dvs.sampling import slice_axis

__all__ = ["mask_surface", "interpolate_mask", "marching_cubes_mesh", "taubin_smooth"]


def mask_surface(mask: np.ndarray, affine: np.ndarray, level: float = 0.5):
    """Marching-cubes surface of a (soft) mask in world mm, faces outward.

    Parameters
    ----------
    mask : (I, J, K) float ndarray
        Inside above ``level``.
    affine : (4, 4) voxel-to-world matrix of ``mask``.
    """
    from skimage.measure import marching_cubes

    m = np.asarray(mask, dtype=np.float64)
    if m.ndim != 3:
        raise ValueError(f"mask: expected a 3-D array, got shape {m.shape}")
    if not (m > level).any():
        raise ValueError("mask: nothing is inside; there is no surface to extract")
    padded = np.pad(m, 1, mode="constant", constant_values=0.0)
    verts, faces, _, _ = marching_cubes(padded, level=level)
    ijk = verts - 1.0
    V = ijk @ affine[:3, :3].T + affine[:3, 3]
    F = np.ascontiguousarray(faces, dtype=np.int64)
    if enclosed_volume(V, F) < 0:
        F = F[:, ::-1].copy()
    return V, F


def _signed_distance_2d(m2: np.ndarray, spacing2) -> np.ndarray:
    if not m2.any():
        return np.full(m2.shape, 1e3)
    if m2.all():
        return np.full(m2.shape, -1e3)
    out = ndimage.distance_transform_edt(~m2, sampling=spacing2)
    inn = ndimage.distance_transform_edt(m2, sampling=spacing2)
    return np.where(m2, -inn + 0.5 * min(spacing2), out - 0.5 * min(spacing2))


def interpolate_mask(volume: LabelVolume, label, spacing: float | None = None):
    """Shape-based interpolation of ``volume == label`` to (near-)isotropic voxels.

    The slice axis is resampled to ``spacing`` (default: the in-plane pixel size) by
    linear interpolation of per-slice signed distances.

    Returns
    -------
    mask : (I, J, K') float ndarray, 1 inside, 0 outside
    affine : (4, 4) ndarray of the resampled grid
    """
    labels = np.isin(volume.labels, np.atleast_1d(label))
    ax = slice_axis(volume)
    sp = volume.spacing
    inplane = [a for a in range(3) if a != ax]
    target = float(min(sp[inplane])) if spacing is None else float(spacing)
    n = volume.shape[ax]
    if n < 2 or sp[ax] <= 1.01 * target:
        return labels.astype(float), volume.affine.copy()
    m = np.moveaxis(labels, ax, 0)
    sd = np.stack([_signed_distance_2d(m[k], sp[inplane]) for k in range(n)])
    factor = sp[ax] / target
    n_new = int(np.floor((n - 1) * factor)) + 1
    z = np.arange(n_new) / factor
    k0 = np.clip(np.floor(z).astype(int), 0, n - 2)
    w = (z - k0)[:, None, None]
    sd_new = (1 - w) * sd[k0] + w * sd[k0 + 1]
    mask = np.moveaxis((sd_new < 0).astype(float), 0, ax)
    A = volume.affine.copy()
    A[:3, ax] = A[:3, ax] / factor
    return mask, A


def marching_cubes_mesh(volume: LabelVolume, label, spacing: float | None = None):
    """Interp+MC: the surface of the interpolated mask, in world mm."""
    if not np.isin(volume.labels, np.atleast_1d(label)).any():
        raise ValueError(f"{volume.name}: label {label} not present; values found: "
                         + ", ".join(str(int(v)) for v in volume.values))
    mask, A = interpolate_mask(volume, label, spacing)
    return mask_surface(mask, A)


def taubin_smooth(V, F, iterations: int = 30, lam: float = 0.5, mu: float = -0.53):
    """Taubin smoothing (Open3D ``filter_smooth_taubin``); vertex order is kept."""
    import open3d as o3d

    V, F = as_mesh(V, F)
    iterations = as_int_in_range(iterations, "iterations", 0)
    m = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(V), o3d.utility.Vector3iVector(F.astype(np.int32)))
    s = m.filter_smooth_taubin(number_of_iterations=iterations, lambda_filter=lam, mu=mu)
    Vs = np.asarray(s.vertices)
    if Vs.shape != V.shape:
        raise RuntimeError(f"Open3D Taubin smoothing changed the vertex count ({V.shape[0]} -> {Vs.shape[0]})")
    return Vs.copy(), F
