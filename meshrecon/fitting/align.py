"""Initial pose: the anatomical frame of the labels, and the template mapped onto it.

From the labels (paper section 3.1):

* long axis: for a sparse stack (three or more planes with myocardium, slice spacing at
  least twice the pixel size) the line through the per-slice centres of the wall (a circle
  fitted to each slice's myocardium pixels; see :func:`slice_ring`); otherwise the
  principal axis of the cavity (or myocardium) points;
* apex/base sense: the apex is the end whose myocardium lies near the axis (the apical cap),
  the base the end where it lies on the wall (a ring, or the crescent a tilted base leaves);
  where the two ends do not differ so (their mean distances from the axis, over the last 5 %
  of the myocardium at each end, within 0.2 of its overall mean), the end where the cavity
  (or myocardium) is narrower and the myocardium reaches beyond the cavity. The last rule
  alone took the base for the apex on a stack that reaches above a tilted base (its top
  slices hold a little wall and no cavity);
* septal direction: towards the right-ventricle centroid, perpendicular to the long axis
  (this breaks the LV's near-symmetry); without an RV label, the second principal axis;
* scale: mean distance of myocardium points from the long axis against the template's
  over the same axial range.

:func:`initial_pose` maps the template's anatomical frame onto this frame as a
similarity ``(q, s, t)``; the GHD model then refines it (see :mod:`meshrecon.fitting.fit`).
Works for any orientation of the acquisition: everything is in world mm.
"""

from __future__ import annotations

import numpy as np

from ..io.volumes import LabelVolume
from ..ghd.rotation import quaternion_from_matrix
from ..dvs.sampling import is_stack, slice_axis
from ..lv.template import AnatomicalFrame, Template

__all__ = ["AnatomicalFrame", "anatomical_frame", "initial_pose", "slice_ring", "trusted_rings", "RING_SECTORS", "RING_MIN_COVERAGE",
           "RING_MIN_SHARE"]


#: How much nearer the axis (as a fraction of the myocardium's mean distance from it) one end's
#: myocardium must lie than the other's to be taken for the apical cap (measured: 0.48-0.98 apart on
#: the phantoms, sparse, dense and long-axis inputs alike).
SENSE_MARGIN = 0.2


def _unit(v):
    return v / np.linalg.norm(v)


def _points(volumes, value):
    if value is None:
        return np.zeros((0, 3))
    pts = [v.points_of(int(value)) for v in volumes]
    return np.concatenate(pts) if pts else np.zeros((0, 3))


#: Angular sectors around a slice's circle centre that :func:`slice_ring` counts, and the share of
#: them that must hold wall for the centre to be trusted (half the circle).
RING_SECTORS = 24
RING_MIN_COVERAGE = 0.5
#: ... and the least wall a trusted slice holds, as a share of the median over its stack's slices
#: with wall: a sliver of wall (the base's edge) fits a small circle of its own all round it.
RING_MIN_SHARE = 0.25


def slice_ring(P, wall, e1, e2):
    """Centre of one short-axis slice and how far its wall goes round it.

    The centre is that of the circle fitted (algebraically, Kasa) to the wall pixels ``wall``;
    the coverage is the share of :data:`RING_SECTORS` equal angular sectors around it that hold
    wall (1 for a ring or an apical cap, about 0.6 for the crescent a tilted base leaves,
    0.1-0.3 for a sliver of wall above the base). When the wall is too small (< 10 pixels) or the
    fit degenerate (a straight strip), the centre is the centroid of all the slice's labelled
    pixels ``P`` and the coverage 0: nothing says where the circle is.

    A slice that the tilted base cuts holds a crescent of wall, not a ring: its centroid lies
    towards the wall that remains, so a line through centroids leans with the base (3-7 degrees
    on the realistic phantoms with 15-30 degree bases); the circle through the crescent keeps
    its centre (0.4-2.8 degrees). On a whole ring the two agree. A short arc does not fix a
    circle (a sliver of 39 pixels put it 27 mm off): callers trust a centre only from
    :data:`RING_MIN_COVERAGE` on.

    Returns
    -------
    centre : (3,) ndarray
    coverage : float
    """
    c0 = P.mean(axis=0)
    if wall.shape[0] < 10:
        return c0, 0.0
    u, v = (wall - c0) @ e1, (wall - c0) @ e2
    A = np.stack([u, v, np.ones_like(u)], axis=1)
    (a, b, c), *_ = np.linalg.lstsq(A, u * u + v * v, rcond=None)
    r2 = c + 0.25 * (a * a + b * b)
    spread = float(np.sqrt(np.mean(u * u + v * v)))
    if not (np.isfinite(r2) and r2 > 0 and np.hypot(a, b) <= 4.0 * spread):
        return c0, 0.0  # a degenerate fit (a straight strip of wall): keep the centroid
    angle = np.arctan2(v - 0.5 * b, u - 0.5 * a)
    sector = np.floor((angle + np.pi) / (2.0 * np.pi) * RING_SECTORS).astype(int) % RING_SECTORS
    coverage = np.unique(sector).size / RING_SECTORS
    return c0 + 0.5 * a * e1 + 0.5 * b * e2, float(coverage)


def trusted_rings(coverage, wall_pixels) -> np.ndarray:
    """Which slices of one stack have a centre to trust: wall half round it (:data:`RING_MIN_COVERAGE`)
    and at least :data:`RING_MIN_SHARE` of the stack's median wall pixel count."""
    coverage = np.asarray(coverage, float)
    n = np.asarray(wall_pixels, float)
    if n.size == 0:
        return np.zeros(0, bool)
    return (coverage >= RING_MIN_COVERAGE) & (n >= RING_MIN_SHARE * np.median(n))


def _stack_axis(volumes, values):
    """Line through the per-slice centres (:func:`slice_ring`, trusted ones) of the sparsest multi-slice stack,
    or None; ``values[0]`` is the myocardium."""
    best = None
    for v in volumes:
        if not is_stack(v):
            continue
        ax = slice_axis(v)
        e1, e2 = (_unit(v.affine[:3, (ax + i) % 3]) for i in (1, 2))
        e2 = _unit(e2 - e1 * (e1 @ e2))
        cents, weights = [], []
        ijk, W = v.indices_of(values), v.points_of(values)
        ijm, Wm = v.indices_of(values[0]), v.points_of(values[0])
        count = np.bincount(ijk[:, ax], minlength=v.shape[ax])
        ks = np.flatnonzero(count >= 10)
        rings = [slice_ring(W[ijk[:, ax] == k], Wm[ijm[:, ax] == k], e1, e2) for k in ks]
        walls = np.bincount(ijm[:, ax], minlength=v.shape[ax])[ks]
        for k, (centre, _), ok in zip(ks, rings, trusted_rings([c for _, c in rings], walls)):
            if ok:
                cents.append(centre)
                weights.append(count[k])
        if len(cents) >= 3 and (best is None or len(cents) > len(best[0])):
            best = (np.array(cents), np.array(weights, float))
    if best is None:
        return None
    C, w = best
    mu = (C * w[:, None]).sum(0) / w.sum()
    _, _, Vt = np.linalg.svd((C - mu) * np.sqrt(w)[:, None], full_matrices=False)
    return _unit(Vt[0])


def anatomical_frame(volumes, myo: int, cavity: int | None = None, rv: int | None = None) -> AnatomicalFrame:
    """Estimate the LV's anatomical frame from label volumes in one world frame."""
    if isinstance(volumes, LabelVolume):
        volumes = [volumes]
    notes = []
    M = _points(volumes, myo)
    if M.shape[0] < 20:
        raise ValueError(f"myo: only {M.shape[0]} voxels carry the myocardium label {myo}; too few to place the template")
    C = _points(volumes, cavity)
    if cavity is not None and C.shape[0] == 0:
        notes.append(f"cavity label {cavity} has no voxels; orientation from the myocardium alone")
    body = np.vstack([M, C]) if C.shape[0] else M
    values = [myo] + ([cavity] if cavity is not None else [])
    axis = _stack_axis(volumes, values)
    if axis is None:
        ref = C if C.shape[0] >= 50 else body
        mu = ref.mean(axis=0)
        _, _, Vt = np.linalg.svd(ref - mu, full_matrices=False)
        axis = _unit(Vt[0])
        notes.append("long axis from the principal axis of the labelled points")
    else:
        notes.append("long axis through the per-slice wall centres of the stack")
    mu = body.mean(axis=0)
    # sense: the apex is where the shape narrows
    t = (M - mu) @ axis
    radial = np.linalg.norm((M - mu) - np.outer(t, axis), axis=1)
    ref_pts = C if C.shape[0] >= 50 else M
    tr = (ref_pts - mu) @ axis
    rr = np.linalg.norm((ref_pts - mu) - np.outer(tr, axis), axis=1)
    lo, hi = np.quantile(tr, [0.25, 0.75])
    narrow_low = rr[tr <= lo].mean() < rr[tr >= hi].mean()
    gap_low = (tr.min() - t.min()) if C.shape[0] else 0.0
    gap_high = (t.max() - tr.max()) if C.shape[0] else 0.0
    t5, t95 = np.quantile(t, [0.05, 0.95])
    cap_low, cap_high = radial[t <= t5].mean() / radial.mean(), radial[t >= t95].mean() / radial.mean()
    if abs(cap_low - cap_high) > SENSE_MARGIN:
        apex_low = cap_low < cap_high
    elif abs(gap_low - gap_high) > 4.0:
        apex_low = gap_low > gap_high
    else:
        apex_low = narrow_low
    if not apex_low:
        axis = -axis
        t = -t
    # re-centre the axis line on the centroid of the points (per-slice centroid line)
    t_max = float(t.max())
    base = mu + axis * t_max
    R = _points(volumes, rv)
    if R.shape[0] >= 10:
        d = R.mean(axis=0) - mu
        d -= axis * (d @ axis)
        if np.linalg.norm(d) < 1e-6:
            raise ValueError("rv: the right-ventricle centroid lies on the LV long axis; cannot orient the septum")
        septal = _unit(d)
        notes.append("septal direction towards the right-ventricle centroid")
    else:
        _, _, Vt = np.linalg.svd(body - mu - np.outer((body - mu) @ axis, axis), full_matrices=False)
        septal = _unit(Vt[0] - axis * (Vt[0] @ axis))
        notes.append("no right-ventricle label: septal direction is arbitrary (principal in-plane axis)")
    return AnatomicalFrame(
        base_centre=base,
        long_axis=axis,
        septal=septal,
        radius=float(radial.mean()),
        axial_range=(float(t.min() - t_max), 0.0),
        notes=tuple(notes),
    )


def initial_pose(template: Template, frame: AnatomicalFrame):
    """Similarity ``(q, s, t)`` taking the template's anatomical frame onto ``frame``.

    The scale matches the mean radial distance of the template's vertices to that of
    the labelled myocardium over the axial range the labels cover; the template's base
    centre goes to the labels' basal end.
    """
    if template.anatomy is None:
        raise ValueError(f"template {template.name!r}: has no anatomical frame; cannot be aligned")
    a = template.anatomy
    ez, ex = _unit(a.long_axis), _unit(a.septal - a.long_axis * (a.septal @ a.long_axis))
    Rt = np.stack([ex, np.cross(ez, ex), ez], axis=1)  # template frame axes (columns)
    fz, fx = frame.long_axis, frame.septal
    Rf = np.stack([fx, np.cross(fz, fx), fz], axis=1)
    R = Rf @ Rt.T
    X = template.V - a.base_centre
    tz = X @ ez
    rt = np.linalg.norm(X - np.outer(tz, ez), axis=1)
    # axial range of the labels in template units is unknown before the scale: iterate
    s = frame.radius / max(rt.mean(), 1e-9)
    for _ in range(5):
        lo = frame.axial_range[0] / s
        sel = tz >= lo
        s = frame.radius / max(rt[sel].mean(), 1e-9)
    t = frame.base_centre - s * (R @ a.base_centre)
    return quaternion_from_matrix(R), float(s), t
