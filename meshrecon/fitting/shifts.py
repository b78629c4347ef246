"""Breath-hold misregistration: per-slice in-plane shifts, estimated jointly with the shape.

Every short-axis slice of a cine MRI stack is acquired in its own breath-hold, so slices
end up displaced in-plane by 1-5 mm from where their headers place them. Here each such
slice gets a :class:`~meshrecon.fitting.blocks.ShiftsBlock` entry (two unknowns in mm, in
the slice's own in-plane axes):

* **which slices move**: the slices with myocardium of every stack (an input with two or
  more planes); single-slice inputs (long-axis images) are the reference and stay where
  their headers say, unless ``shift_lax``. Slices without myocardium get no shift.
* **gauge**: with a reference, nothing more is needed; without one, the shifts of each
  stack have mean zero (the pose carries the common translation).
* **prior**: a Gaussian on every shift, ``sigma`` mm (:class:`~meshrecon.fitting.objective.ShiftPriorTerm`).
  Unless given, ``sigma`` comes from the data (empirical Bayes): twice the RMS of the
  pre-step's shifts (of the slices it trusts), clipped to 0.1-5 mm. An aligned stack (pre-step
  shifts of a few hundredths of a mm) then holds its slices in place, so that the shape's own
  residual is not absorbed by spurious shifts, while a misregistered one lets them move.
* **initialisation** (before the joint optimisation): the per-slice centres of a stack are
  fitted by a smooth curve along the stack axis (a line, or a parabola from six trusted slices
  on) by iteratively reweighted least squares; a slice's initial shift is its centre's in-plane
  offset from the curve. This is the classical centroid-alignment pre-step, with one change: a
  slice's centre is that of the circle through its wall (:func:`~meshrecon.fitting.align.slice_ring`),
  trusted only where the wall goes half round it and is not a sliver
  (:func:`~meshrecon.fitting.align.trusted_rings`); other slices start at 0. A tilted base cuts
  the basal slices into crescents and, above it, slivers of wall, whose centroids lean by
  several mm with no shift at all: on the realistic phantoms' stacks continued above the base
  the centroids read 3.8 mm RMS of shifts into an aligned stack, the prior widened to 5 mm and
  the 3-D Dice fell to 0.82 (0.97 with the circles). The joint fit then refines the start
  against the shape.
* **schedule**: shifts are held at their initial values in the similarity stage and
  optimised with the shape in every later stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dvs.sampling import SampleSet, slice_axis
from .align import slice_ring, trusted_rings
from .blocks import ShiftsBlock
from .objective import ShiftPriorTerm

__all__ = ["ShiftModel", "slice_axes", "SHIFT_PRIOR_WEIGHT", "SIGMA_RANGE_MM", "SIGMA_FACTOR"]

#: Weight of the Gaussian prior per slice against the soft Dice data term (which is of
#: order 0.01-0.1 near a good fit): a shift of one sigma costs half of it.
SHIFT_PRIOR_WEIGHT = 1e-4
#: Range of the prior's standard deviation chosen from the data (mm), and its factor over
#: the pre-step's RMS shift (which underestimates the truth: the curve absorbs some).
SIGMA_RANGE_MM = (0.1, 5.0)
SIGMA_FACTOR = 2.0


def slice_axes(volumes, slices) -> np.ndarray:
    """``(S, 2, 3)`` orthonormal in-plane directions of every slice, from the image axes.

    The first is the first in-plane image axis; the second the other one made orthogonal
    to it (equal to it for the usual orthogonal affines).
    """
    out = np.zeros((len(slices), 2, 3))
    for s, (i, ax, _) in enumerate(slices):
        A = volumes[i].affine[:3, :3]
        a, b = (A[:, j] for j in range(3) if j != ax)
        e1 = a / np.linalg.norm(a)
        e2 = b - (b @ e1) * e1
        out[s] = e1, e2 / np.linalg.norm(e2)
    return out


def _centre_curve_shifts(C, h, axes, trusted=None):
    """Initial shifts of a stack's slices: their centres' in-plane offsets from a smooth curve.

    ``C`` (k, 3) are the slices' centres (world), ``h`` (k,) their heights along the stack,
    ``axes`` (k, 2, 3) their in-plane directions; ``trusted`` (k,) bool marks the centres the
    curve is fitted to (default all). The others' initial shift is 0: their centre says nothing.
    """
    k = C.shape[0]
    trusted = np.ones(k, bool) if trusted is None else np.asarray(trusted, bool)
    n = int(trusted.sum())
    deg = 1 if n <= 5 else 2
    out = np.zeros((k, 2))
    if n <= deg + 1:
        return out
    Ct, ht = C[trusted], h[trusted]
    X = np.vander(ht - ht.mean(), deg + 1)
    w = np.ones(n)
    for _ in range(10):  # iteratively reweighted (Huber-like) least squares: one bad slice does not drag the curve
        sw = np.sqrt(w)[:, None]
        coef, *_ = np.linalg.lstsq(X * sw, Ct * sw, rcond=None)
        r = np.linalg.norm(Ct - X @ coef, axis=1)
        scale = max(np.median(r), 0.5)
        w = np.minimum(1.0, 1.5 * scale / np.maximum(r, 1e-12))
    offset = Ct - X @ coef  # the content of a slice displaced by s puts its centre s off the curve
    out[trusted] = np.einsum("sk,sak->sa", offset, axes[trusted])
    return out


def _sparse(volume) -> bool:
    """A slice stack (planes at least twice the pixel size apart), not a dense volume like CT."""
    ax = slice_axis(volume)
    sp = volume.spacing
    return bool(sp[ax] >= 2.0 * np.delete(sp, ax).max())


@dataclass
class _StageShifts:
    block: ShiftsBlock
    sigma_mm: float

    def terms(self):
        return [ShiftPriorTerm(self.sigma_mm, SHIFT_PRIOR_WEIGHT)] if self.block.free else []


@dataclass
class ShiftModel:
    """The shift unknowns of a fit, carried from stage to stage (see the module notes)."""

    axes: np.ndarray
    shifted: np.ndarray
    groups: np.ndarray
    gauge: np.ndarray
    shifts: np.ndarray
    initial: np.ndarray
    sigma_mm: float
    sigma_source: str
    slices: tuple
    sources: tuple
    notes: list = field(default_factory=list)

    @classmethod
    def build(cls, volumes, samples: SampleSet, options):
        """The shift model of a fit, or None when ``options.shifts`` is off (or "auto" finds no stack
        of three or more slices of myocardium at least twice the pixel size apart)."""
        mode = options.shifts
        if mode == "none":
            return None
        stacks = [i for i, v in enumerate(volumes) if v.shape[slice_axis(v)] >= 2]
        S = samples.n_slices
        pos = samples.labels > 0.5
        has_myo = np.bincount(samples.slice_ids[pos], minlength=S) > 0
        slice_input = np.array([i for i, _, _ in samples.slices])
        in_stack = np.isin(slice_input, stacks)
        planes = [int(np.sum(has_myo & (slice_input == i))) for i in stacks]
        if mode == "auto" and not any(n >= 3 and _sparse(volumes[i]) for n, i in zip(planes, stacks)):
            return None
        movable = has_myo & (in_stack | bool(options.shift_lax))
        if int(movable.sum()) < 2:
            raise ValueError(
                "shifts: per-slice shifts need at least two image slices with myocardium that can move (a stack); "
                f"found {int(movable.sum())} (single-slice inputs are the reference). Use shifts='none' "
                "(CLI --shifts none)")
        reference = has_myo & ~movable
        groups = np.full(S, -1)
        notes = []
        axes = slice_axes(volumes, samples.slices)
        heights = np.zeros(S)
        for s, (i, ax, k) in enumerate(samples.slices):
            heights[s] = float(k) * np.linalg.norm(volumes[i].affine[:3, ax])
        gauge = np.stack([np.ones(S), heights], axis=1)
        if not reference.any():  # no reference: the common shift and its linear trend are unobservable
            groups = np.where(movable, slice_input, -1)
            notes.append("shifts: no long-axis reference; each stack's slice shifts have zero mean and no linear "
                         "trend along the stack (those are the heart's position and tilt)")
        init = np.zeros((S, 2))
        measured = np.zeros(S, bool)  # slices whose centre the pre-step trusted
        base = {i: next(s for s, sl in enumerate(samples.slices) if sl[0] == i) for i in stacks}
        for i in stacks:
            members = np.flatnonzero(movable & (slice_input == i))
            if members.size >= 3:
                # centre of every slice: the circle through its wall (the centroid of myocardium and
                # cavity where the wall is too small), trusted where the wall goes half round it and is not a sliver (align.trusted_rings)
                v = volumes[i]
                ax = slice_axis(v)
                ijk = v.indices_of([x for x in (options.myo, options.cavity) if x is not None])
                W = v.voxel_to_world(ijk.astype(np.float64))
                ijm = v.indices_of(options.myo)
                Wm = v.voxel_to_world(ijm.astype(np.float64))
                k = members - base[i]
                walls = [Wm[ijm[:, ax] == kk] for kk in k]
                rings = [slice_ring(W[ijk[:, ax] == kk], wall, *axes[s]) for kk, wall, s in zip(k, walls, members)]
                C = np.array([c for c, _ in rings])
                trusted = trusted_rings([cov for _, cov in rings], [len(wall) for wall in walls])
                init[members] = _centre_curve_shifts(C, heights[members], axes[members], trusted)
                measured[members] = trusted
        if not reference.any():
            for grp in np.unique(groups[groups >= 0]):
                m = groups == grp
                Q, _ = np.linalg.qr(gauge[m])
                init[m] -= Q @ (Q.T @ init[m])
        if options.shift_sigma_mm is not None:
            sigma, source = float(options.shift_sigma_mm), "given"
        else:
            pool = measured if measured.any() else movable
            rms = float(np.sqrt(np.mean(np.sum(init[pool] ** 2, axis=1))))
            sigma = float(np.clip(SIGMA_FACTOR * rms, *SIGMA_RANGE_MM))
            source = f"data: {SIGMA_FACTOR:g} x {rms:.3f} mm RMS of the pre-step (circle centres), clipped to " \
                     f"{SIGMA_RANGE_MM[0]:g}-{SIGMA_RANGE_MM[1]:g} mm"
        return cls(axes=axes, shifted=movable, groups=groups, gauge=gauge, shifts=init.copy(), initial=init.copy(),
                   sigma_mm=sigma, sigma_source=source, slices=tuple(samples.slices), sources=tuple(samples.sources),
                   notes=notes)

    def for_stage(self, stage, samples: SampleSet) -> _StageShifts:
        """The shifts block of a stage's sample subset: held in the similarity stage, free after it."""
        block = ShiftsBlock(samples.points, samples.slice_ids, self.axes, self.shifted, self.shifts, self.groups,
                            self.gauge, free=stage.modes != 0)
        return _StageShifts(block, self.sigma_mm)

    def keep(self, stage_shifts: _StageShifts) -> None:
        """Carry a stage's estimates to the next stage."""
        self.shifts = stage_shifts.block.shifts.copy()

    def world(self) -> np.ndarray:
        """``(S, 3)`` world shift of every slice (mm)."""
        return self.shifts[:, :1] * self.axes[:, 0] + self.shifts[:, 1:] * self.axes[:, 1]

    def corrected_points(self, samples: SampleSet) -> np.ndarray:
        """The sample points moved back by their slices' shifts."""
        return samples.points - self.world()[samples.slice_ids]

    def report(self, samples: SampleSet, V=None, F=None, closed: bool = False) -> dict:
        """Every slice's estimated shift (world mm and image axes), and per-slice Dice before/after
        (``closed``: the mesh is a GHD fit of the closed template, see :func:`inside_mask`)."""
        from ..dvs.rasterize import inside_mask
        from ..evaluation.metrics import hard_dice

        W = self.world()
        y = samples.labels > 0.5
        before = after = None
        if V is not None:
            before = inside_mask(V, F, samples.points, closed=closed)
            after = inside_mask(V, F, self.corrected_points(samples), closed=closed)
        rows = []
        for s, (i, ax, k) in enumerate(self.slices):
            m = samples.slice_ids == s
            row = {"input": self.sources[i], "slice": int(k), "shifted": bool(self.shifted[s]),
                   "shift_world_mm": np.round(W[s], 3).tolist(), "shift_image_mm": np.round(self.shifts[s], 3).tolist(),
                   "initial_image_mm": np.round(self.initial[s], 3).tolist()}
            if V is not None and m.any() and y[m].any():
                row["dice_before"] = hard_dice(before[m], y[m])
                row["dice_after"] = hard_dice(after[m], y[m])
            rows.append(row)
        moved = self.shifted
        rms = float(np.sqrt(np.mean(np.sum(W[moved] ** 2, axis=1)))) if moved.any() else 0.0
        return {"sigma_mm": round(self.sigma_mm, 4), "sigma_source": self.sigma_source, "rms_mm": round(rms, 3), "n_shifted": int(moved.sum()), "slices": rows,
                "notes": list(self.notes)}
