"""Breath-hold misregistration applied to label stacks: slices moved in their own planes.

The inverse pair of what :mod:`meshrecon.fitting.shifts` estimates. :func:`shift_slices`
moves the content of chosen slices of a label volume by world in-plane shifts (nearest
neighbour, so labels stay labels; the affine is unchanged: the header still says where the
slice should be); :func:`random_slice_shifts` draws seeded shifts of a given RMS, as a
benchmark's synthetic misregistration of a real stack. ``meshrecon fit --write-corrected``
uses :func:`shift_slices` with the estimated shifts negated.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import shift as nd_shift

from .._validate import as_positive_float
from ..dvs.sampling import slice_axis
from ..io.volumes import LabelVolume

__all__ = ["shift_slices", "random_slice_shifts"]


def _inplane(volume: LabelVolume):
    ax = slice_axis(volume)
    return ax, [a for a in range(3) if a != ax]


def shift_slices(volume: LabelVolume, shifts: dict) -> LabelVolume:
    """A copy of ``volume`` with the content of slice ``k`` moved by ``shifts[k]`` (world mm, (3,)).

    A slice whose content is moved by ``d`` shows at ``x + d`` what belongs at ``x``. The
    component of ``d`` along the slice normal is ignored (the move is in the slice's plane).
    """
    ax, inplane = _inplane(volume)
    lab = volume.labels.copy()
    A = volume.affine[:3, inplane]
    for k, d in shifts.items():
        k = int(k)
        if not 0 <= k < volume.shape[ax]:
            raise ValueError(f"shifts: slice {k} is not in {volume.name} (slices 0..{volume.shape[ax] - 1})")
        d = np.asarray(d, float).reshape(3)
        if not np.all(np.isfinite(d)):
            raise ValueError(f"shifts: slice {k}: expected a finite world shift (mm), got {d}")
        pix = np.linalg.lstsq(A, d, rcond=None)[0]
        idx = [slice(None)] * 3
        idx[ax] = k
        lab[tuple(idx)] = nd_shift(lab[tuple(idx)], pix, order=0, mode="constant", cval=0)
    return LabelVolume(lab, volume.affine.copy(), volume.path, volume.affine_source,
                       tuple(volume.notes) + ("slices moved in-plane (synthetic misregistration)",),
                       volume.xform_codes)


def random_slice_shifts(volume: LabelVolume, rms_mm: float, seed: int = 0, slices=None) -> dict:
    """Seeded in-plane world shifts of RMS ``rms_mm`` for ``slices`` of ``volume`` (default: every slice).

    Each in-plane component is drawn normal with standard deviation ``rms_mm / sqrt(2)``, then
    rounded to whole pixels, so that :func:`shift_slices` (nearest neighbour) applies it exactly:
    the returned shifts are the truth of the shifted stack. Returns ``{slice: (3,) world mm}``.
    """
    rms_mm = as_positive_float(rms_mm, "rms_mm", allow_zero=True)
    ax, inplane = _inplane(volume)
    ks = list(range(volume.shape[ax])) if slices is None else [int(k) for k in slices]
    E = volume.affine[:3, inplane]
    e1 = E[:, 0] / np.linalg.norm(E[:, 0])
    e2 = E[:, 1] - (E[:, 1] @ e1) * e1
    e2 /= np.linalg.norm(e2)
    rng = np.random.default_rng(seed)
    c = rng.normal(0.0, rms_mm / np.sqrt(2.0), (len(ks), 2))
    world = c[:, :1] * e1 + c[:, 1:] * e2
    pix = np.rint(np.linalg.lstsq(E, world.T, rcond=None)[0])  # whole pixels along the image axes
    return {k: E @ pix[:, i] for i, k in enumerate(ks)}
