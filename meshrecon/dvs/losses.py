"""Losses on occupancies, each returning ``(value, dL/do)``, and the DVS composition.

``soft_dice_loss`` is the paper's loss (section 3.2): ``1 - 2 sum w o y / (sum w o + sum w y)``.
``dvs_loss`` composes sample set -> occupancy model -> loss -> gradient with respect to
the mesh vertices: the whole differentiable voxelization and slicing chain.
"""

from __future__ import annotations

import numpy as np

from .._validate import as_choice, as_finite_array, as_positive_float

__all__ = ["soft_dice_loss", "bce_loss", "slice_dice_loss", "dvs_loss", "LOSSES", "hard_dice"]


def _inputs(o, y, w):
    o = as_finite_array(o, "o", shape=(None,))
    y = as_finite_array(y, "y", shape=(o.shape[0],))
    w = np.ones_like(o) if w is None else as_finite_array(w, "w", shape=(o.shape[0],))
    if o.shape[0] == 0:
        raise ValueError("o: expected at least one occupancy, got none (empty sample set?)")
    if np.any(w < 0):
        raise ValueError("w: weights must be non-negative")
    return o, y, w


def soft_dice_loss(o, y, w=None):
    """Soft Dice loss ``1 - 2 I / S`` with ``I = sum w o y`` and ``S = sum w (o + y)``.

    Parameters
    ----------
    o : (N,) float ndarray
        Occupancies in [0, 1].
    y : (N,) float ndarray
        Labels in {0, 1}.
    w : (N,) float ndarray, optional
        Non-negative weights.

    Returns
    -------
    value : float
    grad : (N,) ndarray
        ``dL/do_q = -2 w_q (y_q S - I) / S^2``.
    """
    o, y, w = _inputs(o, y, w)
    if not np.sum(w * y) > 0:
        raise ValueError("y: the soft Dice needs at least one positive (weighted) label")
    inter = float(np.sum(w * o * y))
    s = float(np.sum(w * (o + y)))
    value = 1.0 - 2.0 * inter / s
    grad = -2.0 * w * (y * s - inter) / (s * s)
    return value, grad


def bce_loss(o, y, w=None, clip: float = 1e-7):
    """Weighted binary cross-entropy ``-sum w [y log o + (1 - y) log(1 - o)] / sum w``.

    ``o`` is clipped to ``[clip, 1 - clip]``; the gradient is zero where it is clipped.
    """
    o, y, w = _inputs(o, y, w)
    clip = as_positive_float(clip, "clip")
    sw = float(np.sum(w))
    if sw <= 0:
        raise ValueError("w: weights sum to zero")
    oc = np.clip(o, clip, 1.0 - clip)
    value = -float(np.sum(w * (y * np.log(oc) + (1 - y) * np.log1p(-oc)))) / sw
    grad = -w * (y / oc - (1 - y) / (1 - oc)) / sw
    grad[(o < clip) | (o > 1.0 - clip)] = 0.0
    return value, grad


def slice_dice_loss(o, y, slice_ids, w=None):
    """Mean over slices of the per-slice soft Dice loss (2-D supervision).

    Only slices with at least one positive label count (a slice without the target has
    no Dice to speak of); their number is the mean's denominator.
    """
    o, y, w = _inputs(o, y, w)
    sid = np.asarray(slice_ids)
    if sid.shape != o.shape or not np.issubdtype(sid.dtype, np.integer):
        raise ValueError(f"slice_ids: expected {o.shape[0]} integers, got shape {sid.shape} dtype {sid.dtype}")
    _, inv = np.unique(sid, return_inverse=True)
    inv = inv.ravel()
    n = int(inv.max()) + 1
    I = np.bincount(inv, weights=w * o * y, minlength=n)
    S = np.bincount(inv, weights=w * (o + y), minlength=n)
    P = np.bincount(inv, weights=w * y, minlength=n)
    used = P > 0
    if not used.any():
        raise ValueError("y: no slice has a positive label")
    k = int(used.sum())
    value = float(np.mean(1.0 - 2.0 * I[used] / S[used]))
    coef_y = np.where(used, -2.0 / np.where(S > 0, S, 1.0), 0.0) / k
    coef_1 = np.where(used, 2.0 * I / np.where(S > 0, S * S, 1.0), 0.0) / k
    grad = w * (y * coef_y[inv] + coef_1[inv])
    return value, grad


LOSSES = {"dice": soft_dice_loss, "bce": bce_loss}


def dvs_loss(V, F, samples, occupancy, loss: str = "dice"):
    """DVS: the loss of a mesh against labelled samples, and its gradient to the vertices.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray
    samples : meshrecon.dvs.sampling.SampleSet
    occupancy : object with ``forward(V, F, P) -> (o, vjp)``
        E.g. ``SoftOccupancy(VertexQuadrature(), beta=10)``.
    loss : {"dice", "bce", "slice_dice"}

    Returns
    -------
    value : float
    dV : (n, 3) ndarray
    """
    if samples.n_points == 0:
        raise ValueError("samples: the sample set is empty")
    as_choice(loss, "loss", ("dice", "bce", "slice_dice"))
    o, vjp = occupancy.forward(V, F, samples.points)
    if loss == "slice_dice":
        value, g = slice_dice_loss(o, samples.labels, samples.slice_ids, samples.weights)
    else:
        value, g = LOSSES[loss](o, samples.labels, samples.weights)
    return value, vjp(g)


def hard_dice(a: np.ndarray, b: np.ndarray):
    """Dice ``2 |a & b| / (|a| + |b|)`` of two boolean arrays (None when both are empty)."""
    den = int(a.sum()) + int(b.sum())
    return float(2.0 * np.sum(a & b) / den) if den else None
