"""Labelled sample points from label volumes: the supervision of the DVS loss.

From one or several label volumes in one world frame (a short-axis stack and long-axis
single slices, each with its own affine), take

* positive points: the voxel centres of the target label(s), in world mm;
* negative points: the voxel centres of every other label and of background whose
  centre lies within ``margin_mm`` of the positives' world bounding box;

each with a weight, the input it came from and the image slice it lies in. Only the
image planes are sampled: voxel centres, no interpolation between slices.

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

__all__ = ["SampleSet", "sample_labels", "slice_axis", "check_overlap"]


def slice_axis(volume: LabelVolume) -> int:
    """The index axis along which ``volume`` is a stack of image planes."""
    ones = [a for a, s in enumerate(volume.shape) if s == 1]
    if ones:
        return ones[-1]
    sp = volume.spacing
    return int(np.flatnonzero(sp >= sp.max() - 1e-9)[-1])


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
    """

    points: np.ndarray
    labels: np.ndarray
    weights: np.ndarray
    slice_ids: np.ndarray
    source_ids: np.ndarray
    slices: tuple = ()
    sources: tuple = ()
    options: dict = field(default_factory=dict)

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
        return SampleSet(self.points[m], self.labels[m], self.weights[m], self.slice_ids[m],
                         self.source_ids[m], self.slices, self.sources, dict(self.options))

    def subsample(self, max_points: int | None, seed: int = 0, positive_fraction: float | None = None) -> "SampleSet":
        """A seeded random subset of at most ``max_points`` points, reweighted to estimate the whole.

        Positives and negatives are drawn separately (``positive_fraction`` of the points
        positive; default: as in the set); each kept point's weight is multiplied by the
        inverse of its class's kept fraction, so weighted sums estimate the full set's.
        The kept points stay in their original order.
        """
        if max_points is None or self.n_points <= max_points:
            return self
        max_points = as_int_in_range(max_points, "max_points", 2)
        rng = np.random.default_rng(seed)
        pos, neg = np.flatnonzero(self.labels > 0.5), np.flatnonzero(self.labels < 0.5)
        frac = pos.size / self.n_points if positive_fraction is None else float(positive_fraction)
        if not 0.0 < frac < 1.0:
            raise ValueError(f"positive_fraction: expected a value in (0, 1), got {positive_fraction}")
        n_pos = min(pos.size, max(1, int(round(frac * max_points))))
        n_neg = min(neg.size, max_points - n_pos)
        kp = rng.choice(pos, n_pos, replace=False)
        kn = rng.choice(neg, n_neg, replace=False) if n_neg else np.zeros(0, np.int64)
        W = self.weights.copy()
        W[kp] *= pos.size / max(n_pos, 1)
        if n_neg:
            W[kn] *= neg.size / n_neg
        keep = np.sort(np.concatenate([kp, kn]))
        return SampleSet(self.points[keep], self.labels[keep], W[keep], self.slice_ids[keep], self.source_ids[keep],
                         self.slices, self.sources, dict(self.options))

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
    allpos = np.concatenate([v.voxel_to_world(p.astype(np.float64)) for v, p in zip(volumes, pos_ijk) if p.size])
    lo, hi = allpos.min(axis=0) - margin, allpos.max(axis=0) + margin

    pts, lab, sid, src, slices = [], [], [], [], []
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
        sid.append(base + ijk[keep, ax])
        src.append(np.full(int(keep.sum()), i))
    P, Y = np.concatenate(pts), np.concatenate(lab)
    S, I = np.concatenate(sid).astype(np.int64), np.concatenate(src).astype(np.int64)
    W = np.ones(P.shape[0])
    opts = {"margin_mm": margin, "target": tvals, "ignore": ivals, "seed": seed, "max_points": max_points}
    names = [v.name for v in volumes]
    names = [f"{n}[{i}]" if names.count(n) > 1 else n for i, n in enumerate(names)]
    full = SampleSet(P, Y, W, S, I, tuple(slices), tuple(names), opts)
    return full.subsample(max_points, seed, positive_fraction)
