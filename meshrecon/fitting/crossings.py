"""Slice offsets from where image planes cross: evidence of misregistration that no shape model sees.

Where a long-axis plane crosses a short-axis plane both images show the same line of tissue.
Sample the labels of both images along that line (bilinear in each image's pixel grid, one
profile per tissue class: myocardium, cavity): if the short-axis slice's content was displaced
by ``d`` in its plane (a breath-hold shift), its profile is the long-axis one moved by
``d . u`` along the line direction ``u``. The offset ``delta`` that best matches the two
profiles is therefore one linear equation ``u . d = delta`` for the slice's shift; the long-axis
planes crossing a slice at different angles give its two components by least squares. This is
the classical intersection-based correction of cine stacks (e.g. Sinclair et al. 2017, whose
published correction takes 1.8 +- 1.6 mm of misregistration down to 0.7 +- 0.7 mm), and it
reads the images only: an LV centreline that bends, a tilted base, a shape the template cannot
reach leave these offsets at zero where an alignment of centres, or a fit of the shape,
would read them as shifts.

* :func:`crossing_lines`: every (short-axis slice, reference plane) pair whose line of
  intersection crosses myocardium in both images, with its direction and offset.
* :func:`crossing_shifts`: per slice, the shift those lines give (robust weighted least
  squares), how many lines and how well determined, and the pooled residual of the offsets
  (their noise, which sets how far the joint fit may move a slice from its estimate).

Units are mm, world coordinates; shifts are in each slice's in-plane axes
(:func:`meshrecon.fitting.shifts.slice_axes`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import map_coordinates

from ..dvs.sampling import slice_axis

__all__ = ["CrossingLine", "CrossingShifts", "crossing_lines", "crossing_shifts", "PROFILE_STEP_MM",
           "SEARCH_MM", "MIN_CROSSING_ANGLE_DEG"]

#: Spacing of the samples along an intersection line (mm).
PROFILE_STEP_MM = 0.25
#: Largest offset searched along a line (mm): breath-hold shifts are 1-5 mm, rarely 8.
SEARCH_MM = 8.0
#: Planes closer to parallel than this do not cross along a well-defined line.
MIN_CROSSING_ANGLE_DEG = 20.0
#: Least myocardium a profile must hold in each image (mm along the line).
MIN_WALL_MM = 3.0


@dataclass(frozen=True)
class CrossingLine:
    """One line where a short-axis slice (``slice``, an index into the fit's slice list) crosses a
    reference plane (``reference``, likewise): unit direction ``u`` (world), the measured offset
    ``delta`` (mm, the slice's shift along ``u``), the matching error at the optimum (mean squared
    profile difference) and the weight (edges of the profiles: each localises the offset)."""

    slice: int
    reference: int
    u: np.ndarray
    delta: float
    error: float
    weight: float


@dataclass(frozen=True)
class CrossingShifts:
    """Shifts of the crossed slices from their crossing lines.

    Attributes
    ----------
    shifts : (S, 2) float ndarray
        Per slice, in its in-plane axes (mm); 0 where ``observed`` is False.
    observed : (S,) bool ndarray
        Slices with lines at two directions at least :data:`MIN_CROSSING_ANGLE_DEG` apart
        (both components determined).
    lines : (S,) int ndarray
        Lines per slice.
    noise_mm : float
        Pooled robust RMS of the offsets' residuals (mm): how well the lines agree.
    all_lines : tuple of CrossingLine
        Every line measured.
    """

    shifts: np.ndarray
    observed: np.ndarray
    lines: np.ndarray
    noise_mm: float
    all_lines: tuple


def _plane(volume, k):
    """Origin and unit normal of plane ``k`` of ``volume``."""
    ax = slice_axis(volume)
    A = volume.affine[:3, :3]
    others = [a for a in range(3) if a != ax]
    ijk = np.zeros(3)
    ijk[ax] = k
    n = np.cross(A[:, others[0]], A[:, others[1]])
    return A @ ijk + volume.affine[:3, 3], n / np.linalg.norm(n)


def _profiles(volume, k, P, classes):
    """Bilinear samples of each class mask of plane ``k`` of ``volume`` at world points ``P`` (in the plane)."""
    ax = slice_axis(volume)
    others = [a for a in range(3) if a != ax]
    ijk = volume.world_to_voxel(P)
    plane = np.take(volume.labels, int(k), axis=ax)
    coords = ijk[:, others].T
    return np.stack([map_coordinates((plane == c).astype(float), coords, order=1, mode="constant", cval=0.0)
                     for c in classes])


def _edges(profile):
    """Number of label edges along a profile (crossings of 0.5 by any class)."""
    return float(sum(np.count_nonzero(np.diff(np.sign(p - 0.5)) != 0) for p in profile))


def _best_offset(f_slice, f_ref, step, search):
    """Offset ``delta`` (mm) minimising the mean squared difference between the slice's profile moved
    back by ``delta`` and the reference's; parabolic refinement around the best sample."""
    n = f_ref.shape[1]
    m = int(round(search / step))
    # f_slice was sampled on a grid 2m samples longer: index j + m is the reference's sample j
    errs = np.array([np.mean((f_slice[:, m + s: m + s + n] - f_ref) ** 2) for s in range(-m, m + 1)])
    i = int(np.argmin(errs))
    frac = 0.0
    if 0 < i < errs.size - 1:
        a, b, c = errs[i - 1], errs[i], errs[i + 1]
        den = a - 2 * b + c
        if den > 0:
            frac = float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
    return (i - m + frac) * step, float(errs[i])


def crossing_lines(volumes, slices, movable, reference, classes) -> list:
    """Lines where a movable slice crosses a reference plane, each with its measured offset.

    Parameters
    ----------
    volumes : list of LabelVolume
    slices : sequence of (input, axis, index)
        The fit's image slices (:attr:`meshrecon.dvs.sampling.SampleSet.slices`).
    movable, reference : (S,) bool ndarray
        Which slices get a shift, and which planes are the reference (long-axis images).
    classes : sequence of int
        Label values profiled (the myocardium first, then e.g. the cavity).

    Returns
    -------
    list of CrossingLine
    """
    myo = classes[0]
    out = []
    refs = np.flatnonzero(reference)
    geo = {s: _plane(volumes[slices[s][0]], slices[s][2]) for s in set(np.flatnonzero(movable)) | set(refs)}
    # each reference plane's myocardium in world mm, once
    walls = {r: volumes[slices[r][0]].points_of(myo) for r in refs}
    step = PROFILE_STEP_MM
    for s in np.flatnonzero(movable):
        vs = volumes[slices[s][0]]
        o_s, n_s = geo[s]
        for r in refs:
            vr = volumes[slices[r][0]]
            o_r, n_r = geo[r]
            u = np.cross(n_s, n_r)
            sin = np.linalg.norm(u)
            if sin < np.sin(np.radians(MIN_CROSSING_ANGLE_DEG)):
                continue
            u /= sin
            # a point on both planes: least-norm solution of n_s.x = n_s.o_s, n_r.x = n_r.o_r
            N = np.stack([n_s, n_r])
            p0 = np.linalg.lstsq(N, np.array([n_s @ o_s, n_r @ o_r]), rcond=None)[0]
            # the stretch of the line inside the reference image's field of view, around its myocardium
            wall = walls[r]
            if wall.shape[0] == 0:
                continue
            t_wall = (wall - p0) @ u
            near = np.abs((wall - p0) - np.outer(t_wall, u)).max(axis=1) <= np.max(vr.spacing)
            if not near.any():
                continue
            lo, hi = t_wall[near].min() - 15.0, t_wall[near].max() + 15.0
            t = lo + step * np.arange(int(np.ceil((hi - lo) / step)) + 1)
            f_ref = _profiles(vr, slices[r][2], p0 + np.outer(t, u), classes)
            m = int(round(SEARCH_MM / step))
            ts = lo + step * np.arange(-m, t.size + m)  # the same samples and m more at each end
            f_sl = _profiles(vs, slices[s][2], p0 + np.outer(ts, u), classes)
            if f_ref[0].sum() * step < MIN_WALL_MM or f_sl[0].sum() * step < MIN_WALL_MM:
                continue
            delta, err = _best_offset(f_sl, f_ref, step, SEARCH_MM)
            if abs(delta) >= SEARCH_MM - step:
                continue  # at the end of the search: no match inside it
            w = min(_edges(f_ref), _edges(f_sl[:, m: m + t.size]))
            if w <= 0:
                continue
            out.append(CrossingLine(int(s), int(r), u, float(delta), err, w))
    return out


def crossing_shifts(volumes, slices, axes, movable, reference, classes) -> CrossingShifts:
    """Per-slice shifts from the crossing lines (module notes), robust to a bad line.

    ``axes`` (S, 2, 3) are the slices' in-plane directions. A slice is ``observed`` when its lines
    span two directions at least :data:`MIN_CROSSING_ANGLE_DEG` apart; a slice crossed along one
    direction only gets the least-norm solution (its component along that direction).
    """
    S = len(slices)
    lines = crossing_lines(volumes, slices, movable, reference, classes)
    shifts = np.zeros((S, 2))
    observed = np.zeros(S, bool)
    count = np.zeros(S, int)
    residuals, rw = [], []
    for s in range(S):
        mine = [ln for ln in lines if ln.slice == s]
        count[s] = len(mine)
        if not mine:
            continue
        A = np.array([[ln.u @ axes[s, 0], ln.u @ axes[s, 1]] for ln in mine])
        b = np.array([ln.delta for ln in mine])
        w0 = np.array([ln.weight for ln in mine])
        w = w0.copy()
        for _ in range(10):  # Huber-like reweighting: one line through a misleading structure does not drag it
            sw = np.sqrt(w)
            d = np.linalg.lstsq(A * sw[:, None], b * sw, rcond=1e-3)[0]
            r = np.abs(A @ d - b)
            scale = max(float(np.median(r)), 0.5)
            w = w0 * np.minimum(1.0, 1.5 * scale / np.maximum(r, 1e-12))
        shifts[s] = d
        sv = np.linalg.svd(A, compute_uv=False)
        observed[s] = sv.size == 2 and sv[1] >= np.sin(np.radians(MIN_CROSSING_ANGLE_DEG))
        if len(mine) > 2:
            residuals += list(A @ d - b)
            rw += list(w0)
    if residuals:
        r, w = np.asarray(residuals), np.asarray(rw)
        noise = float(np.sqrt(np.sum(w * np.minimum(r**2, 4.0)) / np.sum(w)))
    else:
        noise = float("nan")
    return CrossingShifts(shifts, observed, count, noise, tuple(lines))
