"""Labelled sample points from label volumes: the supervision of the DVS loss.

From one or several label volumes in one world frame (a short-axis stack and long-axis
single slices, each with its own affine), take

* positive points: the voxel centres of the target label(s), in world mm;
* negative points: the voxel centres of every other label and of background whose
  centre lies within ``margin_mm`` of the positives' world bounding box;

each with a weight, the input it came from and the image slice it lies in. Only the
image planes are sampled: voxel centres, no interpolation between slices. Negatives within
:data:`NEAR_MM` of a positive are marked ``near``; subsampling draws them apart from the far
ones (:meth:`SampleSet.subsample`), with weights that keep every sum an estimate of the whole.

A slice is one index along an input's slice axis: the axis of length 1 for a single
slice, otherwise the axis with the largest voxel spacing (the last on ties). Slices are
numbered consecutively over all inputs; ``SampleSet.slices`` says which is which.

Cost: one pass over each label grid to find the target voxels (slab by slab, no copy of
the grid), then time and memory O(labelled voxels + voxels within the margin box): about
100 bytes per such voxel. A large field of view around a small heart costs little more
than a cropped one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validate import as_int_in_range, as_positive_float
from ..io.volumes import LabelVolume, label_values_text

__all__ = ["SampleSet", "sample_labels", "slice_axis", "slice_step", "in_plane_pixel", "sparse_planes", "is_stack",
           "STACK_GAP_PIXELS", "check_overlap", "near_positives", "NEAR_MM", "FAR_SHARE"]

#: Negatives this close (mm) to a positive are "near": the band where the labels change, which
#: subsampling favours over the far margin (a dense volume's margin is mostly far negatives).
NEAR_MM = 3.0
#: Share of the negatives' budget the far negatives get when a set is subsampled.
FAR_SHARE = 1.0 / 3.0


def slice_axis(volume: LabelVolume) -> int:
    """The index axis along which ``volume`` is a stack of image planes."""
    ones = [a for a, s in enumerate(volume.shape) if s == 1]
    if ones:
        return ones[-1]
    sp = volume.spacing
    return int(np.flatnonzero(sp >= sp.max() - 1e-9)[-1])


#: Image planes at least this many in-plane pixels apart make a volume a stack of planes (MRI-like: its
#: slices are separate images), closer ones a dense volume (CT-like). The one rule every module uses.
STACK_GAP_PIXELS = 2.0


def slice_step(volume: LabelVolume) -> float:
    """The spacing (mm) between ``volume``'s image planes (its nominal thickness for a single plane)."""
    return float(volume.spacing[slice_axis(volume)])


def in_plane_pixel(volume: LabelVolume) -> float:
    """The larger in-plane pixel size (mm) of ``volume``'s image planes."""
    return float(np.delete(volume.spacing, slice_axis(volume)).max())


def sparse_planes(volume: LabelVolume) -> bool:
    """Whether ``volume``'s planes are :data:`STACK_GAP_PIXELS` pixels or more apart (separate images, like
    an MRI stack or a single plane), rather than a dense volume."""
    return slice_step(volume) >= STACK_GAP_PIXELS * in_plane_pixel(volume)


def is_stack(volume: LabelVolume, min_slices: int = 3) -> bool:
    """Whether ``volume`` is a stack of sparse planes with at least ``min_slices`` of them (:func:`sparse_planes`)."""
    return volume.shape[slice_axis(volume)] >= min_slices and sparse_planes(volume)


@dataclass(frozen=True)
class SampleSet:
    """Labelled points in world mm.

    Attributes
    ----------
    points : (N, 3) float ndarray
    labels : (N,) float ndarray
        1 for positive (inside the target), 0 for negative.
    weights : (N,) float ndarray
        Per-point weights (1, or the inverse kept fraction after subsampling, so sums
        estimate the full set).
    slice_ids : (N,) int ndarray
        Index into ``slices``.
    source_ids : (N,) int ndarray
        Index of the input volume.
    slices : tuple of (int, int, int)
        ``(input index, axis, index along the axis)`` of every slice.
    sources : tuple of str
        Names of the inputs.
    options : dict
        How the set was made (for reports).
    near : (N,) bool ndarray or None
        Negatives within :data:`NEAR_MM` of a positive of the full set (the band where the
        labels change), found once before any subsampling; None: not known.
    values : (N,) int ndarray or None
        Every point's label value in its input (e.g. which negatives are cavity), None: not known.
    """

    points: np.ndarray
    labels: np.ndarray
    weights: np.ndarray
    slice_ids: np.ndarray
    source_ids: np.ndarray
    slices: tuple = ()
    sources: tuple = ()
    options: dict = field(default_factory=dict)
    near: np.ndarray | None = None
    values: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def n_positive(self) -> int:
        return int(np.sum(self.labels > 0.5))

    @property
    def n_negative(self) -> int:
        return self.n_points - self.n_positive

    @property
    def n_slices(self) -> int:
        return len(self.slices)

    def subset(self, mask) -> "SampleSet":
        """The points where ``mask`` is true (weights unchanged)."""
        m = np.asarray(mask, dtype=bool)
        return self._take(m, self.weights[m])

    def _take(self, index, weights) -> "SampleSet":
        return SampleSet(self.points[index], self.labels[index], weights, self.slice_ids[index], self.source_ids[index],
                         self.slices, self.sources, dict(self.options),
                         None if self.near is None else self.near[index],
                         None if self.values is None else self.values[index])

    def subsample(self, max_points: int | None, seed: int = 0, positive_fraction: float | None = None) -> "SampleSet":
        """A seeded random subset of at most ``max_points`` points, reweighted to estimate the whole.

        Drawn by strata, each kept point's weight multiplied by the inverse of its stratum's
        kept fraction, so weighted sums (the soft Dice's) estimate the full set's:

        * positives: ``positive_fraction`` of the points (default: as in the set);
        * negatives: when the set knows which lie near a positive (``near``), those get
          ``1 - FAR_SHARE`` of the negatives' budget and the far ones ``FAR_SHARE``:
          the far negatives (most of a dense volume's margin) are easy, the near ones are
          where the surface is. A stratum with fewer points than its share gives the rest
          to the others.

        The kept points stay in their original order.
        """
        if max_points is None or self.n_points <= max_points:
            return self
        max_points = as_int_in_range(max_points, "max_points", 2)
        rng = np.random.default_rng(seed)
        pos = np.flatnonzero(self.labels > 0.5)
        frac = pos.size / self.n_points if positive_fraction is None else float(positive_fraction)
        if not 0.0 < frac < 1.0:
            raise ValueError(f"positive_fraction: expected a value in (0, 1), got {positive_fraction}")
        neg = self.labels < 0.5
        if self.near is None:
            strata = [pos, np.flatnonzero(neg)]
            shares = [frac, 1.0 - frac]
        else:
            strata = [pos, np.flatnonzero(neg & self.near), np.flatnonzero(neg & ~self.near)]
            shares = [frac, (1.0 - frac) * (1.0 - FAR_SHARE), (1.0 - frac) * FAR_SHARE]
        counts = _allocate([k.size for k in strata], shares, max_points)
        W = self.weights.copy()
        kept = []
        for idx, n in zip(strata, counts):
            if n == 0:
                continue
            k = rng.choice(idx, n, replace=False)
            W[k] *= idx.size / n
            kept.append(k)
        keep = np.sort(np.concatenate(kept))
        return self._take(keep, W[keep])

    def summary(self) -> dict:
        """Sizes for reports."""
        return {
            "points": self.n_points,
            "positive": self.n_positive,
            "negative": self.n_negative,
            "slices": self.n_slices,
            "inputs": list(self.sources),
            **self.options,
        }


def _allocate(sizes, shares, budget: int) -> list:
    """Points per stratum: ``budget`` split by ``shares``, none above its stratum's size, what a full
    stratum cannot take passed on to the others in proportion; rounded by largest remainders."""
    sizes = np.asarray(sizes, float)
    w = np.where(sizes > 0, np.asarray(shares, float), 0.0)
    total = min(float(budget), sizes.sum())
    target = np.zeros_like(sizes)
    capped = sizes <= 0
    while True:  # water-filling: at most one pass per stratum
        free = ~capped
        if not free.any():
            break
        left = total - target[capped].sum()
        ws = w[free].sum()
        target[free] = left * (w[free] / ws if ws > 0 else 1.0 / free.sum())
        over = free & (target >= sizes)
        if not over.any():
            break
        target[over] = sizes[over]
        capped |= over
    counts = np.floor(target + 1e-9).astype(np.int64)
    short = int(round(total)) - int(counts.sum())
    if short > 0:
        order = np.argsort(-(target - counts) - 1e-12 * np.arange(sizes.size))  # stable largest remainders
        room = [k for k in order if counts[k] < sizes[k]]
        for k in room[:short]:
            counts[k] += 1
    return counts.tolist()


def near_positives(points, labels, radius_mm: float) -> np.ndarray:
    """Negatives within ``radius_mm`` (inclusive) of a positive (a k-d tree over the positives)."""
    from scipy.spatial import cKDTree

    pos = labels > 0.5
    out = np.zeros(labels.shape[0], bool)
    if pos.any() and (~pos).any():
        d, _ = cKDTree(points[pos]).query(points[~pos], distance_upper_bound=radius_mm * (1.0 + 1e-9))
        out[~pos] = np.isfinite(d)
    return out


def _as_values(target, name):
    vals = [target] if np.isscalar(target) else list(target)
    if not vals:
        raise ValueError(f"{name}: expected at least one label value")
    out = []
    for v in vals:
        if isinstance(v, bool) or not float(v).is_integer():
            raise TypeError(f"{name}: label values must be integers, got {v!r}")
        out.append(int(v))
    return out


def _index_box(volume: LabelVolume, lo, hi):
    """``(start, stop)`` voxel index ranges covering the world box ``[lo, hi]``, or None if empty."""
    corners = np.array(np.meshgrid(*zip(lo, hi), indexing="ij")).reshape(3, -1).T
    ijk = volume.world_to_voxel(corners)
    start = np.maximum(np.floor(ijk.min(axis=0)).astype(np.int64) - 1, 0)
    stop = np.minimum(np.ceil(ijk.max(axis=0)).astype(np.int64) + 2, volume.shape)
    if np.any(stop <= start):
        return None
    return start, stop


def check_overlap(volumes) -> None:
    """Several inputs must overlap in world space (one subject, one scanner frame)."""
    if len(volumes) < 2:
        return
    boxes = [v.world_bounds() for v in volumes]
    lo = np.max([b[0] for b in boxes], axis=0)
    hi = np.min([b[1] for b in boxes], axis=0)
    if not np.all(lo <= hi):
        desc = "; ".join(f"{v.name}: {np.round(b[0], 1).tolist()}..{np.round(b[1], 1).tolist()} mm"
                         for v, b in zip(volumes, boxes))
        raise ValueError(f"volumes: inputs do not overlap in world space ({desc}); are they of the same subject and frame?")


def sample_labels(
    volumes,
    target,
    margin_mm: float = 10.0,
    ignore=(),
    max_points: int | None = None,
    positive_fraction: float | None = None,
    seed: int = 0,
) -> SampleSet:
    """Positive and negative sample points from label volumes.

    Parameters
    ----------
    volumes : LabelVolume or sequence of LabelVolume
        Inputs in one world frame.
    target : int or sequence of int
        Label value(s) inside the surface to fit (e.g. the myocardium).
    margin_mm : float
        Negatives are kept within this distance of the positives' bounding box.
    ignore : sequence of int
        Label values that are neither positive nor negative (e.g. "unknown").
    max_points : int, optional
        Seeded random subsampling to at most this many points.
    positive_fraction : float, optional
        With ``max_points``: the share of positives to keep (default: as in the data).
    seed : int
        Seed of the subsampling (the result is deterministic for a given seed).

    Returns
    -------
    SampleSet
    """
    if isinstance(volumes, LabelVolume):
        volumes = [volumes]
    volumes = list(volumes)
    if not volumes:
        raise ValueError("volumes: expected at least one label volume")
    for v in volumes:
        if not isinstance(v, LabelVolume):
            raise TypeError(f"volumes: expected LabelVolume objects, got {type(v).__name__}")
    tvals = _as_values(target, "target")
    ivals = _as_values(ignore, "ignore") if np.size(ignore) else []
    if set(tvals) & set(ivals):
        raise ValueError(f"ignore: label values {sorted(set(tvals) & set(ivals))} are also targets")
    margin = as_positive_float(margin_mm, "margin_mm", allow_zero=True)
    seed = as_int_in_range(seed, "seed", 0)
    if max_points is not None:
        max_points = as_int_in_range(max_points, "max_points", 2)

    check_overlap(volumes)

    pos_ijk = [v.indices_of(tvals) for v in volumes]
    if not any(p.size for p in pos_ijk):
        found = "; ".join(f"{v.name}: {label_values_text(v.values)}" for v in volumes)
        raise ValueError(f"target: label value(s) {label_values_text(tvals)} not present in any input; values found: {found}")
    allpos = np.concatenate([v.points_of(tvals) for v, p in zip(volumes, pos_ijk) if p.size])
    lo, hi = allpos.min(axis=0) - margin, allpos.max(axis=0) + margin

    pts, lab, sid, src, val, slices = [], [], [], [], [], []
    for i, v in enumerate(volumes):
        ax = slice_axis(v)
        base = len(slices)
        slices += [(i, ax, k) for k in range(v.shape[ax])]
        # only the index box whose voxel centres can fall in the world box [lo, hi]: the cost
        # follows the labelled region and its margin, not the field of view
        box = _index_box(v, lo, hi)
        if box is None:
            continue
        start, stop = box
        sub = v.labels[tuple(slice(a, b) for a, b in zip(start, stop))]
        ijk = np.indices(sub.shape).reshape(3, -1).T + start
        flat = sub.reshape(-1)
        world = v.voxel_to_world(ijk.astype(np.float64))
        is_pos = np.isin(flat, tvals)
        is_neg = ~is_pos & ~np.isin(flat, ivals) & np.all((world >= lo) & (world <= hi), axis=1)
        keep = is_pos | is_neg
        pts.append(world[keep])
        lab.append(is_pos[keep].astype(np.float64))
        val.append(flat[keep].astype(np.int64))
        sid.append(base + ijk[keep, ax])
        src.append(np.full(int(keep.sum()), i))
    P, Y = np.concatenate(pts), np.concatenate(lab)
    S, I = np.concatenate(sid).astype(np.int64), np.concatenate(src).astype(np.int64)
    W = np.ones(P.shape[0])
    opts = {"margin_mm": margin, "target": tvals, "ignore": ivals, "seed": seed, "max_points": max_points}
    names = [v.name for v in volumes]
    names = [f"{n}[{i}]" if names.count(n) > 1 else n for i, n in enumerate(names)]
    full = SampleSet(P, Y, W, S, I, tuple(slices), tuple(names), opts, near_positives(P, Y, NEAR_MM),
                     np.concatenate(val))
    return full.subsample(max_points, seed, positive_fraction)
