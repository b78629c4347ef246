"""What a scanner gives of a phantom: dense stacks, sparse short-axis stacks, long-axis slices,
breath-hold shifts and label noise, and cine sequences of them."""

from __future__ import annotations

import numpy as np

from ..._validate import as_choice, as_int_in_range, as_positive_float
from ...io.volumes import LabelVolume
from ...ghd.rotation import quaternion_from_axis_angle, rotation_matrix
from .shape import Phantom

__all__ = ["cine_stack", "cine_lax", "dense_stack", "sax_stack", "breath_hold_shifts", "LAX_VIEWS", "lax_slice"]


def cine_stack(phantoms, n_slices: int = 10, slice_spacing: float = 10.0, **kw) -> list:
    """A short-axis cine stack of a phantom sequence: one :class:`LabelVolume` per frame, all
    on the planes of :func:`sax_stack` of the first frame (ED), fixed in the scanner; a
    breath-hold shift (``shift_mm``) moves a slice alike in every frame.
    Write it as one 4-D NIfTI with :func:`meshrecon.io.cine.write_cine`."""
    first = sax_stack(phantoms[0], n_slices=n_slices, slice_spacing=slice_spacing, **kw)
    shifts = None
    if kw.get("shift_mm", 0.0) > 0:
        shifts = breath_hold_shifts(phantoms[0], n_slices, kw["shift_mm"], kw.get("seed", 0), kw.get("tilt_deg", 4.0))
    return _cine(phantoms, first, shifts, kw)


def cine_lax(phantoms, view: str = "4ch", **kw) -> list:
    """A long-axis cine slice: one single-slice :class:`LabelVolume` per frame, on the plane
    of :func:`lax_slice` at ED, fixed."""
    return _cine(phantoms, lax_slice(phantoms[0], view, **kw), None, kw)


def _cine(phantoms, first: LabelVolume, shifts, kw) -> list:
    return [first] + [_volume(ph, first.affine, first.shape, shifts, kw.get("noise", 0.0), kw.get("seed", 0))
                      for ph in phantoms[1:]]


def _volume(phantom: Phantom, affine: np.ndarray, shape, shifts=None, noise: float = 0.0, seed: int = 0) -> LabelVolume:
    shape = tuple(int(s) for s in shape)
    ijk = np.indices(shape).reshape(3, -1).T.astype(float)
    P = ijk @ affine[:3, :3].T + affine[:3, 3]
    if shifts is not None:  # per-slice world shift of the anatomy (breath-hold misregistration)
        P = P - shifts[ijk[:, 2].astype(int)]
    lab = phantom.labels_at(P).reshape(shape)
    if noise > 0:
        lab = _label_noise(lab, noise, seed)
    return LabelVolume(labels=lab, affine=affine)


def _label_noise(lab: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """Flip a ``fraction`` of boundary pixels to the label of a random in-plane neighbour."""
    rng = np.random.default_rng(seed)
    out = lab.copy()
    shifts = [(1, 0), (-1, 0), (0, 1), (0, -1)]
    boundary = np.zeros(lab.shape, bool)
    for di, dj in shifts:
        boundary |= np.roll(lab, (di, dj), axis=(0, 1)) != lab
    idx = np.argwhere(boundary)
    pick = idx[rng.random(len(idx)) < fraction]
    for i, j, k in pick:
        di, dj = shifts[rng.integers(4)]
        ii, jj = min(max(i + di, 0), lab.shape[0] - 1), min(max(j + dj, 0), lab.shape[1] - 1)
        out[i, j, k] = lab[ii, jj, k]
    return out


def _frame(phantom: Phantom, tilt_deg: float):
    """In-plane axes u, v and normal w of short-axis planes (w close to the long axis)."""
    w = phantom.long_axis
    if tilt_deg:
        axis = np.cross(w, phantom.septal)
        w = rotation_matrix(quaternion_from_axis_angle(axis, np.radians(tilt_deg))) @ w
    u = phantom.septal - w * (phantom.septal @ w)
    u /= np.linalg.norm(u)
    return u, np.cross(w, u), w


def dense_stack(phantom: Phantom, spacing=(1.25, 1.25, 2.0), margin: float = 12.0, oblique: bool = False) -> LabelVolume:
    """A dense 3-D label volume covering the whole phantom (CT-like).

    Axis-aligned with the scanner by default; ``oblique`` uses short-axis planes.
    """
    sp = np.asarray(spacing, float)
    if oblique:
        u, v, w = _frame(phantom, 0.0)
        R = np.stack([u, v, w], axis=1)
    else:
        R = np.eye(3)
    ext = phantom.epi[0] + 40.0, phantom.epi[1] + 40.0, phantom.epi[2] + phantom.base_height
    corners = np.array([[sx, sy, sz] for sx in (-ext[0], ext[0]) for sy in (-ext[1], ext[1])
                        for sz in (-(phantom.base_height + phantom.epi[2]) - margin, margin)])
    W = phantom.to_world(corners) @ R  # corners in the grid frame
    lo, hi = W.min(axis=0), W.max(axis=0)
    shape = np.ceil((hi - lo) / sp).astype(int) + 1
    A = np.eye(4)
    A[:3, :3] = R * sp
    A[:3, 3] = R @ lo
    return _volume(phantom, A, shape)


def sax_stack(
    phantom: Phantom,
    n_slices: int = 5,
    slice_spacing: float = 16.0,
    pixel: float = 1.5,
    fov: float = 120.0,
    tilt_deg: float = 4.0,
    shift_mm: float = 0.0,
    noise: float = 0.0,
    seed: int = 0,
    top_mm: float = -6.0,
) -> LabelVolume:
    """A sparse short-axis stack from near the apex to near the base (MRI-like).

    Parameters
    ----------
    n_slices : int
        Number of planes (2 or more).
    slice_spacing : float
        Distance between planes in mm; the first plane is 6 mm below the base, the
        others go towards the apex.
    pixel : float
        In-plane pixel size, mm.
    fov : float
        Square field of view, mm.
    tilt_deg : float
        Tilt of the stack from the true long axis (planning is never perfect).
    shift_mm : float
        RMS in-plane breath-hold shift of each slice (the anatomy moves; the header does not).
    noise : float
        Fraction of boundary pixels given a neighbour's label.
    top_mm : float
        Axial position of the first (basal) plane's centre from the base centre (default 6 mm below).
    """
    n_slices = as_int_in_range(n_slices, "n_slices", 2, 60)
    u, v, w = _frame(phantom, tilt_deg)
    top = float(top_mm)
    step = as_positive_float(slice_spacing, "slice_spacing")
    n_in = int(round(fov / pixel))
    centre0 = phantom.centre + phantom.long_axis * (top - step * (n_slices - 1))
    A = np.eye(4)
    A[:3, 0], A[:3, 1], A[:3, 2] = u * pixel, v * pixel, w * step
    A[:3, 3] = centre0 - (u + v) * pixel * (n_in - 1) / 2
    shifts = breath_hold_shifts(phantom, n_slices, shift_mm, seed, tilt_deg) if shift_mm > 0 else None
    return _volume(phantom, A, (n_in, n_in, n_slices), shifts, noise, seed)


def breath_hold_shifts(phantom: Phantom, n_slices: int, shift_mm: float, seed: int = 0,
                       tilt_deg: float = 4.0) -> np.ndarray:
    """The world in-plane shifts (mm, ``(n_slices, 3)``) that :func:`sax_stack` gives its slices.

    With the same ``n_slices``, ``shift_mm``, ``seed`` and ``tilt_deg``, slice ``k`` of the
    stack shows the anatomy moved by row ``k`` (each component of the in-plane shift is
    normal with standard deviation ``shift_mm / sqrt(2)``, so the RMS shift is
    ``shift_mm``). The truth for testing a shift correction.
    """
    u, v, _ = _frame(phantom, tilt_deg)
    if shift_mm <= 0:
        return np.zeros((int(n_slices), 3))
    rng = np.random.default_rng(seed + 1)
    return rng.normal(0.0, shift_mm / np.sqrt(2), (int(n_slices), 2)) @ np.stack([u, v])


#: In-plane direction of each long-axis view, degrees from the septal axis towards +y.
LAX_VIEWS = {"4ch": 0.0, "2ch": 90.0, "3ch": 135.0}


def lax_slice(phantom: Phantom, view: str = "4ch", pixel: float = 1.5, fov: float = 140.0, noise: float = 0.0,
              seed: int = 0) -> LabelVolume:
    """A single long-axis plane through the apex: ``"4ch"`` contains the septal direction,
    ``"2ch"`` is perpendicular to it, ``"3ch"`` (through the outflow tract) lies between them,
    at 135 degrees from the septal direction towards anterior (+y)."""
    as_choice(view, "view", LAX_VIEWS)
    return _radial_slice(phantom, LAX_VIEWS[view], pixel, fov, noise, seed)


def _radial_slice(phantom: Phantom, angle_deg: float, pixel: float, fov: float = 140.0, noise: float = 0.0,
                  seed: int = 0) -> LabelVolume:
    """A long-axis plane through the axis, its in-plane direction ``angle_deg`` from the septal
    axis towards +y."""
    w = phantom.long_axis
    ang = np.radians(angle_deg)
    s = np.cos(ang) * phantom.septal + np.sin(ang) * np.cross(w, phantom.septal)
    n_in = int(round(fov / pixel))
    mid = phantom.centre - w * 0.5 * (phantom.base_height + phantom.epi[2])
    A = np.eye(4)
    A[:3, 0], A[:3, 1], A[:3, 2] = s * pixel, w * pixel, np.cross(s, w) * 8.0
    A[:3, 3] = mid - (s + w) * pixel * (n_in - 1) / 2
    return _volume(phantom, A, (n_in, n_in, 1), None, noise, seed)
