"""The base plane: where the myocardium ends at the base, from the labels, and the rim brought there.

A real left ventricle's base (the mitral and aortic annulus) is not perpendicular to its
long axis: it is tilted 15-30 degrees to the short-axis planes. The template's basal rim is
a plane perpendicular to its axis, so the fit needs a way to tilt it, and a start that does.

Estimate (:func:`base_plane`). Around the long axis of the labels' anatomical frame, the
myocardium points are binned into angular sectors; in each sector the top of the wall (the
largest axial coordinate) is one sample of the base's height there:

* a long-axis image gives it to a pixel: its plane contains the axis, so in the sectors it
  crosses it shows the wall ending;
* a short-axis stack gives it to a slice: the base lies between the highest slice with
  myocardium in that sector and the next one up (half a spacing is added; a sector whose
  top is the stack's last slice is censored: the base may be anywhere above);
* a dense volume gives it to a voxel, per sector (censored in the same way);
* a short-axis plane on its own gives nothing: its top is its own height;
* where the base crosses a stack's slice (above the highest slice whose wall goes all round
  the axis, a slice holds an arc of wall), the two ends of the arc lie on the base, at that
  slice's height, to a few pixels (:func:`_crossings`, kind 1). A stack that reaches above
  the base has one or more such slices at different heights: together they fix the tilt
  (on the realistic stacks continued 16 mm above the base, the range of allowed tilts is
  5.5-15 degrees wide, 9-22.5 by the sector tops alone; the estimate itself hardly changes: errors
  1.5-4.1 degrees, mean 3.0, against 0.8-5.7, mean 3.0, by the sector tops; the same with 20 %
  label noise on the boundary).
  One crossing slice (a stack that stops below the base) gives one level line, which does not.

A weighted least-squares plane ``t = h + alpha x + beta y`` (axial height over the frame's
septal and anterior coordinates) through those samples, each weighted by the inverse of its
quantisation variance (pixel or slice spacing squared), is the base plane. When the
uncensored sector tops do not surround the axis (a short-axis stack alone that stops below
the base), it is the censored fit of :func:`_plane_fit` through the sector tops, without the
arcs' ends.

When the wall reaches the stack's last slice in (nearly) every sector, nothing shows where the
base is, only that it lies above that slice: the plane through the censored tops, placed
:data:`UNSEEN_RISE` of a step above the slice, is then where it is expected (``unseen``), and the
fit holds the rim's mean height there by a prior (:class:`meshrecon.fitting.terms.RimHeightTerm`);
without it the similarity and the modes leave the unseen base wherever the template's proportions
put it (1-2 mm above the slice on the real 5-slice stacks: cavities 2-5 % small).

How well the samples determine the tilt (:func:`tilt_range`): each sample bounds the base's
height at its place (between the highest slice with wall and the next one up, above the top
slice where censored, within a pixel for a long-axis plane); the planes that meet every bound
(within ``TILT_TOLERANCE_MM``, for the outflow-tract notch) span a range of tilts. A short-axis
stack that stops below the base leaves it wide: on the realistic phantoms every tilt from
0-5 to 45 degrees fits the six stacks alone; with long-axis planes it shrinks to a few degrees.
The fit warns when the rim is held at an estimate whose range is wider than ``TILT_RANGE_WARN_DEG``.

Block (:class:`meshrecon.fitting.blocks.BaseBlock`, template frame, the fields from :func:`base_field`): the
rim is lifted along the long axis by ``h + p x/R + q y/R`` (``R`` the rim's radius), the
lift falling linearly to zero at the apex (by default; or over a fraction ``taper`` of the
template's length), so the wall below is sheared and stretched evenly: a tilted rim
squeezes the rings of the low side by the same factor from base to apex, not all in a band
(which made the triangles there too flat: GAR 0.947 with the lift tapered over 0.6 of
the length on a 29 degree base):

    Y' = Y + w(z) (x_0 + x_1 x/R + x_2 y/R) e_z,      x in mm of rim displacement.

It is linear in its three unknowns and independent of ``Y``: its pull-back is the
projection of the cotangent on its three fields.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..dvs.sampling import slice_axis, sparse_planes
from ..lv.template import AnatomicalFrame
from .base_rim import frame_axes

__all__ = ["BasePlane", "base_samples", "pixel_count", "base_plane", "tilt_range", "TILT_TOLERANCE_MM",
           "TILT_RANGE_WARN_DEG", "on_base_plane", "BASE_MODES", "BASE_PRIOR_SIGMA_MM", "BASE_PRIOR_WEIGHT",
           "UNSEEN_RISE", "UNSEEN_SECTORS", "RIM_PRIOR_WEIGHT", "unseen_base"]

#: ``fit``: the base block is free in every GHD stage (started from :func:`base_plane`);
#: ``none``: no base block (the template's rim stays perpendicular to its axis, up to the modes).
BASE_MODES = ("fit", "none")
#: Gaussian prior of the rim's lift about the labels' base plane (mm), and its weight against the
#: soft Dice data term: a lift 10 mm off the estimate costs 0.01 (a Dice point). (30 mm gained up to
#: 0.003 Dice on the real cases and cost the 5-slice phantom 0.007.)
BASE_PRIOR_SIGMA_MM = 10.0
BASE_PRIOR_WEIGHT = 1e-2
#: Where no input shows the base (:class:`BasePlane` ``unseen``: a short-axis stack whose last slice holds
#: the wall all round), the rim is expected this fraction of a slice step above that slice, and held there
#: by a prior of weight ``RIM_PRIOR_WEIGHT`` and width ``step / sqrt(12)`` (a uniform spread over the step).
#: A real base is tilted, so the wall above the last full ring thins out: on the real UK Biobank-style stacks
#: (5 slices, ED / ES) a third of a step gave Dice 0.931 / 0.974 and cavities -2.1 / +1.0 %, a quarter
#: 0.930 / 0.974 and -3.9 / -1.6 %, a half 0.922 / 0.958 and +0.7 / +6.2 %; without the prior (the rim where
#: the similarity leaves it, 1-2 mm above the slice) 0.926 / 0.973 and -5.4 / -2.2 %.
UNSEEN_RISE = 1.0 / 3.0
#: The fraction of the sector tops that must be censored at the last slice for the base to be unseen: the
#: rest (at most 3 of 24 sectors, 45 degrees of arc) is taken for a notch, the outflow tract, rather than a
#: tilt. The real 10 mm and 5-slice stacks leave 0-3 sectors below their last slice (dense truth: bases
#: tilted 8 degrees), the realistic phantoms' 15-29 degree bases 5-8 (a tilt the censored fit recovers).
UNSEEN_SECTORS = 0.85
RIM_PRIOR_WEIGHT = 1e-2
#: Prior width of the base's slopes (tan 25 degrees) in the censored fit of a short-axis stack alone.
SLOPE_PRIOR = float(np.tan(np.radians(25.0)))
_SECTORS = 24
#: Angular bins (5 degrees) in which a stack's slices are searched for the ends of their wall, and
#: the height uncertainty of such an end in pixels (:func:`_crossings`).
_TIP_BINS = 72
_TIP_SIGMA_PIXELS = 2.0
#: Slack (mm) of the height bounds in :func:`tilt_range` (a real base is not a plane), and the width
#: of its range (degrees) above which a fit whose rim is held at the estimate warns.
TILT_TOLERANCE_MM = 2.0
TILT_RANGE_WARN_DEG = 10.0


@dataclass(frozen=True)
class BasePlane:
    """A base plane in world mm.

    Attributes
    ----------
    centre : (3,) ndarray
        Where the plane meets the long axis.
    normal : (3,) ndarray
        Unit normal, towards the base (positive along the long axis).
    slopes : (2,) ndarray
        ``(alpha, beta)``: axial rise per mm along the frame's septal and anterior directions.
    n_samples : int
        Samples of the base's height (sectors, or sides of a long-axis plane).
    pixel_samples : int
        How many of them are accurate to a pixel (long-axis planes, dense volumes) rather
        than to a slice step.
    residual_mm : float
        RMS residual of the samples from the plane (weighted).
    tilt_range_deg : tuple of float or None
        The tilts (to the frame's long axis) of the planes the samples allow (:func:`tilt_range`);
        None if no plane meets them all.
    unseen : bool
        No input shows the base: a short-axis stack whose last slice holds the wall (nearly) all
        round; the plane is where the base is expected, :data:`UNSEEN_RISE` of a step above that slice.
    step_mm : float or None
        The stack's slice step, when ``unseen``.
    """

    centre: np.ndarray
    normal: np.ndarray
    slopes: np.ndarray
    n_samples: int
    pixel_samples: int
    residual_mm: float
    tilt_range_deg: tuple | None = None
    unseen: bool = False
    step_mm: float | None = None

    def tilt_deg(self, axis) -> float:
        """Angle (degrees) between the plane's normal and ``axis``."""
        c = abs(float(self.normal @ axis)) / float(np.linalg.norm(axis))
        return float(np.degrees(np.arccos(min(1.0, c))))


def _tops(volume, myo: int, frame: AnatomicalFrame):
    """Samples ``(x, y, t, sigma, censored, kind)`` of the wall's top in one volume (frame coordinates).

    Only wall points at least half the frame's radius from the axis count (near the axis a
    long-axis plane shows the apex, not the base). A long-axis plane (a single plane within
    60 degrees of containing the axis) gives its top on each side of the axis, to a pixel; a
    single short-axis plane gives nothing (its top is its own height); a stack or a volume
    gives its top per sector, half a slice step above its highest slice with wall there
    (to a pixel for a dense volume); where that is its last slice towards the base the sample
    is censored (``censored`` 1: the wall may go on above, the height is a lower bound). A sparse
    stack also gives the ends of its wall where the base crosses a slice (:func:`_crossings`).
    """
    ijk = volume.indices_of(int(myo))
    if ijk.shape[0] < 10:
        return []
    ex, ey, ez = frame_axes(frame)
    W = volume.points_of(int(myo)) - frame.base_centre
    x, y, t = W @ ex, W @ ey, W @ ez
    far = np.hypot(x, y) >= 0.5 * float(frame.radius or 0.0)
    ijk, x, y, t = ijk[far], x[far], y[far], t[far]
    ax = slice_axis(volume)
    step = float(abs(volume.affine[:3, ax] @ ez))  # axial distance between consecutive slices
    inplane = float(np.delete(volume.spacing, ax).max())
    if volume.shape[ax] == 1:
        normal = np.cross(volume.affine[:3, (ax + 1) % 3], volume.affine[:3, (ax + 2) % 3])
        if abs(normal @ ez) / np.linalg.norm(normal) >= np.cos(np.radians(30.0)):
            return []  # a short-axis plane on its own
        # a long-axis plane: its two sides of the axis
        side = np.cross(normal, ez)
        bins = (np.stack([x, y], axis=1) @ np.array([side @ ex, side @ ey]) > 0).astype(np.int64)
        n_bins, censor, lift, sigma = 2, None, 0.0, inplane
    else:
        bins = np.floor((np.arctan2(y, x) + np.pi) / (2 * np.pi) * _SECTORS).astype(np.int64) % _SECTORS
        n_bins = _SECTORS
        censor = volume.shape[ax] - 1 if (volume.affine[:3, ax] @ ez) > 0 else 0
        sparse = sparse_planes(volume)
        lift, sigma = (0.5 * step, step) if sparse else (0.0, max(inplane, step))
    out = []
    for s in range(n_bins):
        m = np.flatnonzero(bins == s)
        if m.size < 3:
            continue
        top = m[np.argmax(t[m])]
        censored = censor is not None and ijk[top, ax] == censor
        out.append((x[top], y[top], t[top] + lift, sigma, float(censored), 0.0))
    if volume.shape[ax] > 1 and sparse_planes(volume):
        out += _crossings(x, y, t, ijk[:, ax], inplane)
    return out


def _crossings(x, y, t, k, inplane):
    """Samples of the base where it crosses the slices of a sparse stack: the ends of the wall.

    Above the highest slice whose wall goes all round the axis, a slice the tilted base cuts
    holds an arc of wall; where the arc ends, the base is at that slice's height, to a few pixels
    (the angle of the end, on a 5-degree grid). Gaps of one bin are closed, arcs of one bin
    dropped (pixelation).
    """
    bins = np.floor((np.arctan2(y, x) + np.pi) / (2 * np.pi) * _TIP_BINS).astype(np.int64) % _TIP_BINS
    slices = np.unique(k)
    height = np.array([t[k == j].mean() for j in slices])
    order = slices[np.argsort(height)]
    occupancy = {j: np.bincount(bins[k == j], minlength=_TIP_BINS) > 0 for j in order}
    full = [i for i, j in enumerate(order) if occupancy[j].all()]
    if not full:
        return []
    out = []
    for j in order[full[-1] + 1:]:
        occ = occupancy[j]
        occ = occ | (np.roll(occ, 1) & np.roll(occ, -1))  # close one-bin gaps
        occ = occ & (np.roll(occ, 1) | np.roll(occ, -1))  # drop one-bin arcs
        if occ.all() or not occ.any():
            continue
        m = np.flatnonzero(k == j)
        ends = [(b, 1.0) for b in np.flatnonzero(occ & ~np.roll(occ, -1))]  # the arc ends counter-clockwise at b
        ends += [(b, -1.0) for b in np.flatnonzero(occ & ~np.roll(occ, 1))]  # ... or clockwise
        for b, side in ends:
            sel = m[bins[m] == b]
            if sel.size:
                a = np.arctan2(y[sel], x[sel])
                e = sel[np.argmax(side * np.angle(np.exp(1j * (a - a.mean()))))]  # the last pixel that way
                out.append((x[e], y[e], t[e], _TIP_SIGMA_PIXELS * inplane, 0.0, 1.0))
    return out


def base_samples(volumes, frame: AnatomicalFrame, myo: int) -> np.ndarray:
    """``(k, 6)`` samples ``(x, y, t, sigma, censored, kind)`` of the base's height in the frame's
    coordinates (mm): the wall's top per sector of every volume, or per side of every long-axis plane
    (kind 0), and the ends of the wall in a stack's slices that the base crosses (kind 1; module notes)."""
    rows = [row for v in volumes for row in _tops(v, myo, frame)]
    return np.asarray(rows, float).reshape(-1, 6)


def pixel_count(samples: np.ndarray, volumes) -> int:
    """How many ``samples`` are accurate to a pixel (their sigma is an in-plane pixel, not a slice step)."""
    pixel = max(float(np.delete(v.spacing, slice_axis(v)).max()) for v in volumes)
    return int(np.count_nonzero((samples[:, 3] <= pixel + 1e-9) & (samples[:, 4] == 0)))


def _enough(A) -> bool:
    quadrants = np.unique(np.floor((np.arctan2(A[:, 1], A[:, 0]) + np.pi) / (np.pi / 2)).astype(int) % 4)
    return len(A) >= 4 and quadrants.size >= 3


def _plane_fit(A, C=None):
    """``(h, alpha, beta)`` and the weighted RMS residual: least squares through the samples ``A``;
    with censored samples ``C``, each a lower bound (a hinge, by active sets), and a Gaussian prior of
    width :data:`SLOPE_PRIOR` on the slopes (the bounds alone let the tilt grow without limit)."""
    M = np.stack([np.ones(len(A)), A[:, 0], A[:, 1]], axis=1)
    sw = 1.0 / A[:, 3]
    if C is None:
        coef = np.linalg.lstsq(M * sw[:, None], A[:, 2] * sw, rcond=None)[0]
    else:
        Mc = np.stack([np.ones(len(C)), C[:, 0], C[:, 1]], axis=1)
        swc = 1.0 / C[:, 3]
        prior = np.array([[0.0, 1.0 / SLOPE_PRIOR, 0.0], [0.0, 0.0, 1.0 / SLOPE_PRIOR]])
        active = np.ones(len(C), bool)
        for _ in range(4 * len(C) + 4):
            Mr = np.vstack([M * sw[:, None], Mc[active] * swc[active, None], prior])
            br = np.concatenate([A[:, 2] * sw, C[active, 2] * swc[active], np.zeros(2)])
            coef = np.linalg.lstsq(Mr, br, rcond=None)[0]
            violated = Mc @ coef < C[:, 2] - 1e-9  # the plane below a lower bound
            if np.array_equal(violated, active):
                break
            active = violated
    res = A[:, 2] - M @ coef
    return coef, float(np.sqrt(np.sum(sw**2 * res**2) / np.sum(sw**2)))


def tilt_range(samples: np.ndarray, tolerance_mm: float = TILT_TOLERANCE_MM, max_tilt_deg: float = 60.0):
    """``(lowest, highest)`` tilt in degrees of the planes that meet every sample's height bounds
    (module notes), or None if none does; 5-degree azimuths by 0.5-degree tilts up to ``max_tilt_deg``.

    Parameters
    ----------
    samples : (k, 5) or (k, 6) ndarray
        :func:`base_samples` (its first five columns ``(x, y, t, sigma, censored)``); the base's height at ``(x, y)`` lies in
        ``[t - sigma/2, t + sigma/2]``, or above ``t - sigma/2`` where censored.
    tolerance_mm : float
        Slack on every bound.
    """
    S = np.asarray(samples, float)
    S = S.reshape(-1, S.shape[-1] if S.ndim == 2 else 5)[:, :5]
    if S.shape[0] < 3:
        return None
    lo = S[:, 2] - 0.5 * S[:, 3] - tolerance_mm
    hi = np.where(S[:, 4] == 1, np.inf, S[:, 2] + 0.5 * S[:, 3] + tolerance_mm)
    az = np.radians(np.arange(0.0, 360.0, 5.0))
    tilts = np.arange(0.0, max_tilt_deg + 0.25, 0.5)
    s = np.tan(np.radians(tilts))
    # the rise of each sample's place along each azimuth: (azimuths, samples)
    rise = np.cos(az)[:, None] * S[None, :, 0] + np.sin(az)[:, None] * S[None, :, 1]
    # a plane (h, tilt, azimuth) meets the bounds iff max(lo - s rise) <= min(hi - s rise): h exists
    shifted = s[:, None, None] * rise[None]  # (tilts, azimuths, samples)
    ok = np.max(lo - shifted, axis=2) <= np.min(hi - shifted, axis=2)
    feasible = tilts[np.any(ok, axis=1)]
    return (float(feasible.min()), float(feasible.max())) if feasible.size else None


def unseen_base(samples: np.ndarray) -> bool:
    """Whether the sector tops say only that the base lies above a stack's last slice: at least
    :data:`UNSEEN_SECTORS` of them are censored there, around the axis (the few below are a notch,
    the outflow tract, not a tilt)."""
    T = samples[samples[:, 5] == 0]
    C = T[T[:, 4] == 1]
    return len(T) > 0 and _enough(C) and len(C) >= UNSEEN_SECTORS * len(T)


def base_plane(volumes, frame: AnatomicalFrame, myo: int, samples: np.ndarray | None = None) -> BasePlane | None:
    """The base plane of the labels (see the module notes), or None when they do not show it.

    Parameters
    ----------
    volumes : sequence of LabelVolume
        In one world frame.
    frame : AnatomicalFrame
        The labels' frame (:func:`meshrecon.fitting.align.anatomical_frame`).
    myo : int
        Myocardium label.
    samples : ndarray, optional
        :func:`base_samples` of these inputs, if already made.

    Returns
    -------
    BasePlane or None
        From the uncensored samples when there are four or more in three or more of the four
        quadrants around the axis; otherwise, from a stack that does not reach the base
        everywhere (three or more uncensored samples, censored ones in other quadrants), the
        censored fit of :func:`_plane_fit`; otherwise None (e.g. a single long-axis plane
        and a stack that reaches above the base nowhere).
    """
    S = base_samples(volumes, frame, myo) if samples is None else np.asarray(samples, float)
    if S.shape[1] == 5:  # samples without the kind column: all sector tops
        S = np.hstack([S, np.zeros((S.shape[0], 1))])
    A, C = S[S[:, 4] == 0], S[S[:, 4] == 1]
    tops = A[A[:, 5] == 0]
    pixels = pixel_count(S, volumes)
    unseen = unseen_base(S) and pixels == 0
    step = None
    if unseen:
        # the wall reaches the stack's last slice nearly all round: the base lies above it, somewhere in the
        # next step, at a tilt nothing shows: a plane square to the frame's axis at the censored tops' mean
        # height, moved from their half step to UNSEEN_RISE. (Parallel to the slices instead, measured again with
        # every default term on: the four real UK Biobank-style stacks 0.0006-0.0040 Dice higher with the signed
        # distance, but with the face quadrature the 5-slice ED and ES stacks 0.0053 and 0.0009 lower, and the
        # 5-slice phantom, whose base is square to its axis and stack tilted 4 degrees, 0.0015 and 0.0065 lower;
        # the real truths' bases are 7-8 degrees from both planes. Neither guess is the better one.)
        used = C[C[:, 5] == 0]
        h, step = float(np.mean(used[:, 2])), float(np.median(used[:, 3]))
        rms = float(np.sqrt(np.mean((used[:, 2] - h) ** 2)))  # how far the last slice is from square to the axis
        coef = np.array([h + (UNSEEN_RISE - 0.5) * step, 0.0, 0.0])
    elif _enough(tops):  # the wall's ends in a slice lie on one level line: they do not make it enough
        used = A
        coef, rms = _plane_fit(A)
    elif len(tops) >= 3 and _enough(S[S[:, 5] == 0]) and pixels == 0:
        # censored: without the wall's ends (with them the plane pivots on the top slice's level line
        # and the midpoints of the sectors below flatten it: tilt errors 0-9.1 vs 1.1-6.8 degrees on the
        # realistic stacks)
        used = np.vstack([tops, C])
        coef, rms = _plane_fit(tops, C)
    else:
        return None
    ex, ey, ez = frame_axes(frame)
    h, alpha, beta = (float(c) for c in coef)
    normal = ez - alpha * ex - beta * ey
    return BasePlane(centre=frame.base_centre + h * ez, normal=normal / np.linalg.norm(normal),
                     slopes=np.array([alpha, beta]), n_samples=len(used), pixel_samples=pixels,
                     residual_mm=rms, tilt_range_deg=tilt_range(S), unseen=unseen, step_mm=step)


def on_base_plane(frame: AnatomicalFrame, plane: BasePlane) -> AnatomicalFrame:
    """``frame`` with its base centre moved to where ``plane`` meets the axis (axial range kept in place)."""
    ez = frame_axes(frame)[2]
    dh = float((plane.centre - frame.base_centre) @ ez)
    lo, hi = frame.axial_range if frame.axial_range is not None else (None, None)
    rng = (lo - dh, hi - dh) if lo is not None else None
    return replace(frame, base_centre=plane.centre.copy(), axial_range=rng,
                   notes=frame.notes + (f"base centre on the base plane from {plane.n_samples} sector tops "
                                        f"({plane.pixel_samples} to a pixel)",))


