"""Breath-hold misregistration: per-slice in-plane shifts, estimated jointly with the shape.

Every short-axis slice of a cine MRI stack is acquired in its own breath-hold, so slices
end up displaced in-plane by 1-5 mm from where their headers place them. Here each such
slice gets a :class:`~meshrecon.fitting.blocks.ShiftsBlock` entry (two unknowns in mm, in
the slice's own in-plane axes):

* **which slices move**: the slices with myocardium of every stack (an input with two or
  more planes); single-slice inputs (long-axis images) are the reference and stay where
  their headers say, unless ``shift_lax``. Slices without myocardium get no shift.
* **evidence, with a reference** (long-axis planes): where a long-axis plane crosses a
  short-axis slice both show one line of tissue; the offset between their label profiles along
  it is the slice's shift along the line (:mod:`meshrecon.fitting.crossings`), measured from the
  images alone. A slice crossed at two angles starts at that measurement and is held within
  :data:`CROSSING_SIGMA_MM` of it (a Gaussian prior about it,
  :class:`~meshrecon.fitting.terms.ShiftPriorTerm`); the others start at 0 with the prior of a
  real breath-hold (:data:`BREATH_HOLD_SIGMA_MM`). The joint fit refines them against the shape.
  On the real patient's own planes (no misregistration) the crossings read 0.31 mm RMS of
  shifts (a quarter pixel) where the joint fit alone, with a prior widened by a pre-step that
  measured anatomy, had moved the slices 0.67 mm to suit the template.
* **evidence, a stack alone**: only the shape. The slices' centres (the circle through each
  slice's wall, :func:`~meshrecon.fitting.align.slice_ring`, trusted where the wall goes half
  round and is not a sliver) are fitted by a smooth curve of degree up to :data:`CURVE_DEGREE`
  along the stack: a real LV's centreline leans and bends by ~10 mm over a stack, which is
  anatomy; the shifts are made orthogonal to that curve's terms (the gauge) and start at the
  centres' offsets from it. Under ``auto`` the correction is on only if those offsets stray by
  more than :data:`DETECT_MM` RMS (degrees of freedom corrected): the real stacks with no
  misregistration stray 0.25-1.29 mm, with 2 mm RMS synthetic shifts 1.41-3.0 mm. Otherwise
  it is off, and the report says why. The prior is :data:`STACK_ALONE_SIGMA_MM`.
* **schedule**: shifts are held at their initial values in the similarity stage and
  optimised with the shape in every later stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..dvs.sampling import SampleSet, slice_axis, sparse_planes
from .align import slice_ring, trusted_rings
from .blocks import ShiftsBlock
from .crossings import crossing_shifts
from .terms import ShiftPriorTerm

__all__ = ["ShiftModel", "slice_axes", "SHIFT_PRIOR_WEIGHT", "BREATH_HOLD_SIGMA_MM", "STACK_ALONE_SIGMA_MM",
           "CROSSING_SIGMA_MM", "CURVE_DEGREE", "DETECT_MM"]

#: Weight of the Gaussian prior per slice against the soft Dice data term (which is of
#: order 0.01-0.1 near a good fit): a shift of one sigma costs half of it.
SHIFT_PRIOR_WEIGHT = 1e-4
#: Prior width of a real breath-hold's in-plane misregistration (mm): 1-3 mm is typical of cine
#: stacks (published corrections start from 1.8 +- 1.6 mm).
BREATH_HOLD_SIGMA_MM = 2.0
#: The prior's width for a stack alone (mm): its shifts have no evidence but the shape, so they are held
#: tighter than a breath-hold's spread (on the real stacks with 2 mm RMS synthetic shifts, 1 mm recovered
#: 21 % of the Dice lost on average, 2 mm 18 %, with fewer fits ending below the uncorrected one).
STACK_ALONE_SIGMA_MM = 1.0
#: How far a slice measured by its plane crossings may move from that measurement (mm, one sigma).
CROSSING_SIGMA_MM = 0.5
#: Degree of the smooth curve along a stack alone that is the heart's own (its position, lean, bend).
CURVE_DEGREE = 3
#: A stack alone is corrected under "auto" only if its slices' centres stray from that curve by more
#: than this (mm RMS): the real stacks without misregistration stray 0.25-1.29 mm (a bent LV, crescents).
DETECT_MM = 1.35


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


def _centre_curve_shifts(C, h, axes, trusted=None, deg: int = 1):
    """Initial shifts of a stack's slices: their centres' in-plane offsets from a smooth curve of degree ``deg``.

    ``C`` (k, 3) are the slices' centres (world), ``h`` (k,) their heights along the stack,
    ``axes`` (k, 2, 3) their in-plane directions; ``trusted`` (k,) bool marks the centres the
    curve is fitted to (default all). The others' initial shift is 0: their centre says nothing.
    Returns the shifts (k, 2), the RMS offset of the trusted centres corrected for the curve's
    unknowns (``sqrt(sum |r|^2 / dof)``, mm) and those degrees of freedom.
    """
    k = C.shape[0]
    trusted = np.ones(k, bool) if trusted is None else np.asarray(trusted, bool)
    n = int(trusted.sum())
    out = np.zeros((k, 2))
    if n <= deg + 1:
        return out, 0.0, 0
    Ct, ht = C[trusted], h[trusted]
    X = np.vander((ht - ht.mean()) / 10.0, deg + 1)
    w = np.ones(n)
    for _ in range(10):  # iteratively reweighted (Huber-like) least squares: one bad slice does not drag the curve
        sw = np.sqrt(w)[:, None]
        coef, *_ = np.linalg.lstsq(X * sw, Ct * sw, rcond=None)
        r = np.linalg.norm(Ct - X @ coef, axis=1)
        scale = max(np.median(r), 0.5)
        w = np.minimum(1.0, 1.5 * scale / np.maximum(r, 1e-12))
    offset = Ct - X @ coef  # the content of a slice displaced by s puts its centre s off the curve
    out[trusted] = np.einsum("sk,sak->sa", offset, axes[trusted])
    dof = n - deg - 1
    return out, float(np.sqrt(np.sum(out[trusted] ** 2) / dof)), dof


@dataclass
class _StageShifts:
    block: ShiftsBlock
    sigma_mm: np.ndarray
    centre: np.ndarray

    def terms(self):
        if not self.block.free:
            return []
        i = self.block.index
        return [ShiftPriorTerm(np.repeat(self.sigma_mm[i], 2), SHIFT_PRIOR_WEIGHT, self.centre[i].ravel())]


@dataclass
class ShiftModel:
    """The shift unknowns of a fit, carried from stage to stage (see the module notes).

    ``centre`` (S, 2) and ``slice_sigma`` (S,) are every slice's prior (mm, in its own axes);
    ``sigma_mm`` the width reported; ``evidence`` what set the start (crossings or centres).
    """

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
    centre: np.ndarray
    slice_sigma: np.ndarray
    evidence: dict
    notes: list = field(default_factory=list)

    @classmethod
    def build(cls, volumes, samples: SampleSet, options, notes: list | None = None):
        """The shift model of a fit, or None when ``options.shifts`` is off, or "auto" finds no stack of three
        or more slices of myocardium at least twice the pixel size apart, or (a stack alone) finds no evidence
        of misregistration beyond the heart's own bend (the reason is appended to ``notes``)."""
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
        if mode == "auto" and not any(n >= 3 and sparse_planes(volumes[i]) for n, i in zip(planes, stacks)):
            return None
        movable = has_myo & (in_stack | bool(options.shift_lax))
        if int(movable.sum()) < 2:
            raise ValueError(
                "shifts: per-slice shifts need at least two image slices with myocardium that can move (a stack); "
                f"found {int(movable.sum())} (single-slice inputs are the reference). Use shifts='none' "
                "(CLI --shifts none)")
        reference = has_myo & ~movable
        axes = slice_axes(volumes, samples.slices)
        heights = np.zeros(S)
        for s, (i, ax, k) in enumerate(samples.slices):
            heights[s] = float(k) * np.linalg.norm(volumes[i].affine[:3, ax])
        values = [x for x in (options.myo, options.cavity) if x is not None]
        if reference.any():
            return cls._from_crossings(volumes, samples, options, movable, reference, axes, heights, values)
        return cls._from_stack(volumes, samples, options, movable, axes, heights, values, slice_input, stacks,
                               notes if notes is not None else [])

    @classmethod
    def _from_crossings(cls, volumes, samples, options, movable, reference, axes, heights, values):
        """With a reference (long-axis planes): every crossed slice starts at, and is held near, the offset its
        plane crossings measure (:mod:`meshrecon.fitting.crossings`); the others at 0, with the prior of a
        real breath-hold."""
        S = samples.n_slices
        cs = crossing_shifts(volumes, samples.slices, axes, movable, reference, values)
        obs = cs.observed & movable
        init = np.where(obs[:, None], cs.shifts, 0.0)
        given = options.shift_sigma_mm is not None
        sig_obs = float(options.shift_sigma_mm) if given else CROSSING_SIGMA_MM
        sig_un = float(options.shift_sigma_mm) if given else BREATH_HOLD_SIGMA_MM
        source = "given" if given else (
            f"plane crossings: {int(obs.sum())} of {int(movable.sum())} slices measured by "
            f"{len(cs.all_lines)} lines (offsets agree to {cs.noise_mm:.2f} mm RMS), held within "
            f"{CROSSING_SIGMA_MM:g} mm of their measurement; the others {BREATH_HOLD_SIGMA_MM:g} mm about 0")
        evidence = {"method": "plane crossings", "measured_slices": int(obs.sum()), "lines": len(cs.all_lines),
                    "offset_noise_mm": None if not np.isfinite(cs.noise_mm) else round(cs.noise_mm, 3)}
        gauge = np.stack([np.ones(S), heights], axis=1)
        return cls(axes=axes, shifted=movable, groups=np.full(S, -1), gauge=gauge, shifts=init.copy(),
                   initial=init.copy(), sigma_mm=sig_obs, sigma_source=source, slices=tuple(samples.slices),
                   sources=tuple(samples.sources), notes=[], centre=init.copy(),
                   slice_sigma=np.where(obs, sig_obs, sig_un), evidence=evidence)

    @classmethod
    def _from_stack(cls, volumes, samples, options, movable, axes, heights, values, slice_input, stacks, notes):
        """A stack alone: the slices' circle centres against a smooth (up to cubic) curve along the stack; the
        shifts are orthogonal to that curve's terms (a bent, leaning heart is anatomy) and, under "auto", on
        only where the centres stray from the curve by more than the heart's own shape does."""
        S = samples.n_slices
        init = np.zeros((S, 2))
        groups = np.where(movable, slice_input, -1)
        deg = np.ones(S, int)
        residuals, dofs = [], []
        base = {i: next(s for s, sl in enumerate(samples.slices) if sl[0] == i) for i in stacks}
        for i in stacks:
            members = np.flatnonzero(movable & (slice_input == i))
            if members.size < 3:
                continue
            v = volumes[i]
            ax = slice_axis(v)
            ijk, W = v.indices_of(values), v.points_of(values)
            ijm, Wm = v.indices_of(options.myo), v.points_of(options.myo)
            k = members - base[i]
            walls = [Wm[ijm[:, ax] == kk] for kk in k]
            rings = [slice_ring(W[ijk[:, ax] == kk], wall, *axes[s]) for kk, wall, s in zip(k, walls, members)]
            C = np.array([c for c, _ in rings])
            trusted = trusted_rings([cov for _, cov in rings], [len(wall) for wall in walls])
            d = int(np.clip(int(trusted.sum()) - 2, 1, CURVE_DEGREE))
            deg[members] = d
            off, rms, dof = _centre_curve_shifts(C, heights[members], axes[members], trusted, d)
            init[members] = off
            if dof > 0:
                residuals.append(rms)
                dofs.append(dof)
        stray = float(np.sqrt(np.sum(np.square(residuals) * dofs) / np.sum(dofs))) if dofs else 0.0
        if options.shifts == "auto" and stray <= DETECT_MM:
            notes.append(f"shifts: auto: off: the slices' centres stray {stray:.2f} mm RMS from a smooth curve along "
                         f"the stack (at most {DETECT_MM:g} mm is the heart's own shape); with no long-axis reference "
                         "misregistration that small cannot be told from anatomy (--shifts inplane forces it)")
            return None
        d = int(deg[movable].min())  # one degree for every stack (the gauge has one set of columns)
        gauge = np.vander((heights - heights[movable].mean()) / 10.0, d + 1)
        for grp in np.unique(groups[groups >= 0]):
            m = groups == grp
            Q, _ = np.linalg.qr(gauge[m])
            init[m] -= Q @ (Q.T @ init[m])
        if options.shift_sigma_mm is not None:
            sigma, source = float(options.shift_sigma_mm), "given"
        else:
            sigma, source = STACK_ALONE_SIGMA_MM, (f"a stack alone: {STACK_ALONE_SIGMA_MM:g} mm (the shape is its only "
                                                   f"evidence); the centres stray {stray:.2f} mm RMS from its smooth curve")
        note = (f"shifts: no long-axis reference; each stack's slice shifts are orthogonal to a polynomial of "
                f"degree {d} along the stack (the heart's position, lean and bend)")
        evidence = {"method": "circle centres against a smooth curve", "stray_mm": round(stray, 3),
                    "detect_mm": DETECT_MM, "curve_degree": d}
        return cls(axes=axes, shifted=movable, groups=groups, gauge=gauge, shifts=init.copy(), initial=init.copy(),
                   sigma_mm=sigma, sigma_source=source, slices=tuple(samples.slices), sources=tuple(samples.sources),
                   notes=[note], centre=np.zeros((S, 2)), slice_sigma=np.full(S, sigma), evidence=evidence)

    def for_stage(self, stage, samples: SampleSet) -> _StageShifts:
        """The shifts block of a stage's sample subset: held in the similarity stage, free after it."""
        block = ShiftsBlock(samples.points, samples.slice_ids, self.axes, self.shifted, self.shifts, self.groups,
                            self.gauge, free=stage.modes != 0)
        return _StageShifts(block, self.slice_sigma, self.centre)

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
        from ..dvs.losses import hard_dice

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
                "notes": list(self.notes), "evidence": self.evidence}
