"""Analytic left-ventricle phantoms and the label volumes a scanner would give of them.

A phantom is defined by inequalities in its own frame (mm; long axis ``+z`` from apex to
base, base plane ``z = 0``, septum towards ``+x``), posed in the world by a rotation and
a translation:

* cavity: inside the endocardial spheroid ``(x/a)^2 + (y/b)^2 + ((z + h)/c)^2 <= 1``
  with ``z <= 0``;
* myocardium: inside the epicardial spheroid, outside the endocardial one, ``z <= 0``;
* right ventricle: a crescent against the septum, outside the (dilated) epicardium.

Cavity and wall volumes are known in closed form, so measurements can be checked against
the truth. End-systole shrinks the cavity, thickens the wall and shortens the ventricle.

Acquisitions return :class:`~meshrecon.io.volumes.LabelVolume` objects (labels
0 background, 1 cavity, 2 myocardium, 3 right ventricle by default): a dense stack, a
sparse short-axis stack on planes perpendicular to the long axis, and long-axis single
slices (four- and two-chamber-like), with optional breath-hold shifts and label noise.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace

import numpy as np

from .._validate import as_choice, as_int_in_range, as_positive_float
from ..io.volumes import LabelVolume, write_labels
from ..ghd.rotation import quaternion_from_axis_angle, rotation_matrix
from .template import spheroid_cap_volume

__all__ = [
    "breath_hold_shifts",
    "cohort_subject",
    "write_phantom_cohort",
    "surface_motion",
    "LABELS",
    "Phantom",
    "end_diastole",
    "end_systole",
    "dense_stack",
    "sax_stack",
    "lax_slice",
    "write_sample_set",
    "contraction",
    "cardiac_cycle",
    "cycle_strains",
    "cine_stack",
    "cine_lax",
    "realistic_case",
    "LAX_VIEWS",
]

#: Default label values.
LABELS = {"cavity": 1, "myocardium": 2, "rv": 3}


@dataclass(frozen=True)
class Phantom:
    """An analytic LV (mm) and its pose in the world.

    Attributes
    ----------
    endo, epi : (a, b, c)
        Semi-axes of the endocardial and epicardial spheroids (x, y, long axis).
    base_height : float
        Distance of the spheroid centres below the base plane.
    rotation : (3, 3) ndarray
        Phantom frame to world.
    centre : (3,) ndarray
        World position of the base centre.
    base_tilt_deg, base_tilt_azimuth_deg : float
        The base (the mitral/aortic annulus) tilted about the base centre by this angle from
        the plane perpendicular to the long axis, rising towards the azimuth (degrees from
        the septal axis towards +y); 0 (default) is the flat base.
    notch_mm, notch_azimuth_deg, notch_width_deg : float
        An outflow-tract notch: the base lowered by up to ``notch_mm`` around that azimuth
        (Gaussian in angle, standard deviation ``notch_width_deg``).
    """

    endo: tuple = (25.0, 23.0, 66.0)
    epi: tuple = (33.0, 31.0, 73.0)
    base_height: float = 13.0
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    centre: np.ndarray = field(default_factory=lambda: np.zeros(3))
    phase: str = "ED"
    base_tilt_deg: float = 0.0
    base_tilt_azimuth_deg: float = 0.0
    notch_mm: float = 0.0
    notch_azimuth_deg: float = 45.0
    notch_width_deg: float = 25.0

    @property
    def flat_base(self) -> bool:
        return self.base_tilt_deg == 0.0 and self.notch_mm == 0.0

    def base_height_at(self, x, y):
        """Local height of the base surface above the base centre's plane at ``(x, y)`` (mm)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        az = np.radians(self.base_tilt_azimuth_deg)
        z = np.tan(np.radians(self.base_tilt_deg)) * (x * np.cos(az) + y * np.sin(az))
        if self.notch_mm:
            d = (np.degrees(np.arctan2(y, x)) - self.notch_azimuth_deg + 180.0) % 360.0 - 180.0
            z = z - self.notch_mm * np.exp(-0.5 * (d / self.notch_width_deg) ** 2)
        return z

    def base_rim(self, n: int = 360) -> np.ndarray:
        """World points ``(2 n, 3)`` of the wall's basal rim, notch included: where the endocardial and
        epicardial spheroids meet the base surface, at ``n`` equal angles each.

        The least-squares plane through them is what :func:`meshrecon.fitting.base_plane.rim_normal`
        measures on a fitted mesh; with a notch it leans 2-4 degrees from :attr:`base_normal`.
        """
        phi = np.linspace(0.0, 2.0 * np.pi, int(n), endpoint=False)
        out = []
        for a, b, c in (self.endo, self.epi):
            f = np.ones_like(phi)
            for _ in range(20):  # the spheroid's section at the base's height there: a fixed point
                z = self.base_height_at(f * a * np.cos(phi), f * b * np.sin(phi))
                f = np.sqrt(np.clip(1.0 - ((z + self.base_height) / c) ** 2, 0.0, 1.0))
            x, y = f * a * np.cos(phi), f * b * np.sin(phi)
            out.append(np.stack([x, y, self.base_height_at(x, y)], axis=1))
        return self.to_world(np.vstack(out))

    @property
    def base_normal(self) -> np.ndarray:
        """World unit normal of the tilted base plane (towards the base; the notch aside)."""
        az, t = np.radians(self.base_tilt_azimuth_deg), np.tan(np.radians(self.base_tilt_deg))
        n = np.array([-t * np.cos(az), -t * np.sin(az), 1.0])
        return self.rotation @ (n / np.linalg.norm(n))

    def _cap_volume_ml(self, abc) -> float:
        if self.flat_base:
            return spheroid_cap_volume(*abc, self.base_height) / 1000.0
        return _cut_spheroid_volume(tuple(abc), self.base_height, self) / 1000.0

    @property
    def cavity_volume_ml(self) -> float:
        return self._cap_volume_ml(self.endo)

    @property
    def myocardial_volume_ml(self) -> float:
        return self._cap_volume_ml(self.epi) - self.cavity_volume_ml

    @property
    def long_axis(self) -> np.ndarray:
        return self.rotation[:, 2].copy()

    @property
    def septal(self) -> np.ndarray:
        return self.rotation[:, 0].copy()

    @property
    def apex(self) -> np.ndarray:
        return self.to_world(np.array([[0.0, 0.0, -(self.base_height + self.epi[2])]]))[0]

    def to_local(self, P: np.ndarray) -> np.ndarray:
        return (np.asarray(P, float) - self.centre) @ self.rotation

    def to_world(self, X: np.ndarray) -> np.ndarray:
        return np.asarray(X, float) @ self.rotation.T + self.centre

    def labels_at(self, P: np.ndarray, labels: dict = LABELS) -> np.ndarray:
        """Label of each world point ``(N, 3)``."""
        X = self.to_local(P)
        x, y, z = X[:, 0], X[:, 1], X[:, 2]
        h = self.base_height

        def inside(abc, dil=0.0):
            a, b, c = (s + dil for s in abc)
            return (x / a) ** 2 + (y / b) ** 2 + ((z + h) / c) ** 2 <= 1.0

        below = z <= (0.0 if self.flat_base else self.base_height_at(x, y))
        out = np.zeros(X.shape[0], dtype=np.int64)
        # right ventricle: an ellipsoid on the septal side, outside the dilated LV
        rv_c = np.array([self.epi[0] + 2.0, 0.0, -0.45 * self.epi[2]])
        rv = (((x - rv_c[0]) / 24.0) ** 2 + ((y - rv_c[1]) / 36.0) ** 2 + ((z - rv_c[2]) / (0.5 * self.epi[2])) ** 2 <= 1.0)
        out[rv & below & ~inside(self.epi, 3.0)] = labels["rv"]
        out[inside(self.epi) & below] = labels["myocardium"]
        out[inside(self.endo) & below] = labels["cavity"]
        return out


def _cut_spheroid_volume(abc, h, phantom, step: float = 0.05) -> float:
    """Volume (mm^3) of the spheroid ``abc`` (centre ``h`` below the base centre) below the
    phantom's base surface: the integral over ``(x, y)`` of each column's length, on a grid
    of ``step`` mm (midpoint rule; error well below 0.1 %)."""
    a, b, c = abc
    x = np.arange(-a + step / 2, a, step)
    out = 0.0
    for y0 in np.arange(-b + step / 2, b, step):  # row by row: bounded memory
        r2 = (x / a) ** 2 + (y0 / b) ** 2
        m = r2 < 1.0
        half = c * np.sqrt(1.0 - r2[m])
        top = np.minimum(-h + half, phantom.base_height_at(x[m], np.full(m.sum(), y0)))
        out += float(np.maximum(top - (-h - half), 0.0).sum())
    return out * step * step


def end_diastole(rotation=None, centre=None, scale: float = 1.0) -> Phantom:
    """A typical adult LV at end-diastole (cavity about 120 ml), in an oblique pose.

    The default pose tilts the long axis about 35 degrees from the scanner z axis, as a
    real heart lies, and places the base centre at (10, -20, 30) mm.
    """
    scale = as_positive_float(scale, "scale")
    R = rotation if rotation is not None else rotation_matrix(quaternion_from_axis_angle([0.6, -0.8, 0.2], 0.62))
    c = np.array([10.0, -20.0, 30.0]) if centre is None else np.asarray(centre, float)
    base = Phantom()
    return Phantom(
        endo=tuple(scale * s for s in base.endo),
        epi=tuple(scale * s for s in base.epi),
        base_height=scale * base.base_height,
        rotation=np.asarray(R, float),
        centre=c,
        phase="ED",
    )


def end_systole(ed: Phantom, radial: float = 0.72, longitudinal: float = 0.88) -> Phantom:
    """The same ventricle at end-systole.

    The endocardium contracts radially by ``radial`` and longitudinally by
    ``longitudinal``; the wall thickens so that the myocardial volume is nearly kept
    (incompressibility), and the base descends towards the apex (the base centre stays,
    the apex rises).
    """
    a, b, c = ed.endo
    A, B, C = ed.epi
    h = ed.base_height
    endo = (a * radial, b * radial, c * longitudinal)
    hs = h * longitudinal
    target = spheroid_cap_volume(A, B, C, h) - spheroid_cap_volume(a, b, c, h) + spheroid_cap_volume(*endo, hs)
    # epicardium: shrink longitudinally like the cavity, and radially just enough to keep the wall volume
    Cs = C * longitudinal + (1 - longitudinal) * 2.0
    lo, hi = 0.5, 1.2
    for _ in range(80):
        k = 0.5 * (lo + hi)
        if spheroid_cap_volume(A * k, B * k, Cs, hs) > target:
            hi = k
        else:
            lo = k
    k = 0.5 * (lo + hi)
    return replace(ed, endo=endo, epi=(A * k, B * k, Cs), base_height=hs, phase="ES")


def contraction(phase: float, es_fraction: float = 0.35) -> float:
    """How far through systolic contraction a phase of the cycle is: 0 at ED, 1 at ES.

    ``phase`` in [0, 1) (0 is end-diastole); a cosine ramp up to ``es_fraction`` (ES, a
    third of the cycle as in a resting heart), a cosine ramp back down to the next ED.
    Smooth and periodic.
    """
    p = float(phase) % 1.0
    e = float(es_fraction)
    if not 0.0 < e < 1.0:
        raise ValueError(f"es_fraction: expected a fraction of the cycle in (0, 1), got {es_fraction!r}")
    if p <= e:
        return 0.5 * (1.0 - np.cos(np.pi * p / e))
    return 0.5 * (1.0 + np.cos(np.pi * (p - e) / (1.0 - e)))


def cardiac_cycle(ed: Phantom, n_frames: int = 25, es_fraction: float = 0.35, radial: float = 0.72,
                  longitudinal: float = 0.88) -> list:
    """A dynamic phantom: ``n_frames`` evenly spaced phases of one cycle, frame 0 at ED.

    Frame ``k`` is :func:`end_systole` of ``ed`` with the radial and longitudinal
    factors scaled by :func:`contraction` of its phase, so the cavity volume is analytic
    at every frame, the myocardial volume is the same at every frame to rounding
    (incompressible), the base descends and the walls thicken; the true ES frame is the
    one nearest ``es_fraction`` of the cycle.
    """
    n = as_int_in_range(n_frames, "n_frames", 2, 200)
    out = []
    for k in range(n):
        f = contraction(k / n, es_fraction)
        ph = end_systole(ed, 1.0 - f * (1.0 - radial), 1.0 - f * (1.0 - longitudinal)) if f > 0 else ed
        out.append(replace(ph, phase=f"frame {k}"))
    return out


def _arc(p: float, c: float, top: float, n: int = 4001) -> float:
    """Length of the meridian of the spheroid (semi-axis ``p`` across, ``c`` along) from its
    apex up to the level ``top`` above its centre."""
    th = np.linspace(0.0, np.arccos(-top / c), n)
    return float(np.trapezoid(np.sqrt((p * np.cos(th)) ** 2 + (c * np.sin(th)) ** 2), th))


def _perimeter(p: float, q: float, n: int = 4001) -> float:
    th = np.linspace(0.0, 2.0 * np.pi, n)
    return float(np.trapezoid(np.sqrt((p * np.sin(th)) ** 2 + (q * np.cos(th)) ** 2), th))


def cycle_strains(phantoms, reference: int = 0) -> dict:
    """Analytic global longitudinal and circumferential strains (%) of a phantom sequence.

    The measures :func:`meshrecon.cycle.strain.global_strains` takes on a mesh, here on
    the analytic surfaces: the longitudinal length is the mean of the four meridians in the
    planes through the long axis along and across the septal direction (apex to base); the
    circumferential length is the perimeter in the plane half-way between the base and the
    endocardial apex. Mid-wall: the mean of the endocardial and epicardial lengths.
    Strain: relative change from frame ``reference`` (ED), in percent.

    Returns
    -------
    dict of (T,) ndarrays: ``gls_endo``, ``gcs_endo``, ``gls_mid``, ``gcs_mid``.
    """
    L = {k: [] for k in ("l_endo", "c_endo", "l_mid", "c_mid")}
    for ph in phantoms:
        h = ph.base_height
        a, b, c = ph.endo
        A, B, C = ph.epi
        le = 0.5 * (_arc(a, c, h) + _arc(b, c, h))
        lp = 0.5 * (_arc(A, C, h) + _arc(B, C, h))
        z = 0.5 * (h - c)  # half-way between the base (z = h) and the endocardial apex (z = -c), spheroid frame
        ce = _perimeter(a * np.sqrt(1 - (z / c) ** 2), b * np.sqrt(1 - (z / c) ** 2))
        cp = _perimeter(A * np.sqrt(1 - (z / C) ** 2), B * np.sqrt(1 - (z / C) ** 2))
        L["l_endo"].append(le)
        L["c_endo"].append(ce)
        L["l_mid"].append(0.5 * (le + lp))
        L["c_mid"].append(0.5 * (ce + cp))
    out = {}
    for k, name in (("l_endo", "gls_endo"), ("c_endo", "gcs_endo"), ("l_mid", "gls_mid"), ("c_mid", "gcs_mid")):
        x = np.asarray(L[k])
        out[name] = 100.0 * (x / x[reference] - 1.0)
    return out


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


def surface_motion(ed: Phantom, es: Phantom, P, wall: str = "endo") -> np.ndarray:
    """Where points of the ED ``wall`` (world mm, ``(N, 3)``) go at ES: the analytic motion.

    Each wall of :func:`end_systole` is its ED spheroid scaled about its own centre, with
    the centre moved from ``base_height`` to the ES ``base_height`` below the base; a point
    goes with that affine map (the homogeneous deformation the phantom defines). The
    reference motion for strains.
    """
    as_choice(wall, "wall", ("endo", "epi"))
    a0, a1 = (ed.endo, es.endo) if wall == "endo" else (ed.epi, es.epi)
    X = ed.to_local(P)
    X = X + [0.0, 0.0, ed.base_height]  # about the spheroid centre
    X = X * (np.asarray(a1) / np.asarray(a0))
    return es.to_world(X - [0.0, 0.0, es.base_height])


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


def realistic_case(seed: int, lax: int | None = None, sax_above_mm: float | None = None,
                   shift_mm: float = 0.0) -> dict:
    """A phantom and acquisition geometry like a real scan's, drawn from ``seed``.

    The base tilted 15-30 degrees from the short-axis planes towards a random azimuth, with
    an outflow-tract notch 3-8 mm deep; walls 6-12 mm thick; 6-12 short-axis planes 8-18 mm
    apart covering base to apex (the first 4-10 mm below the base centre), tilted 2-8
    degrees from the true long axis, 1.4-1.8 mm pixels; 2-5 long-axis planes (4-, 2- and
    3-chamber, then planes at random angles), ``lax`` of them if given. ``sax_above_mm``: the
    stack goes on with planes at the same spacing until one is at least that far above the base
    centre (a stack planned to reach above the annulus; the planes below are the same).
    ``shift_mm``: RMS in-plane breath-hold shift of the short-axis slices (:func:`sax_stack`,
    seeded by ``seed``); the long-axis planes stay where their headers say.

    Returns
    -------
    dict
        ``phantom``, ``sax`` (LabelVolume), ``lax`` (list of LabelVolume), ``shifts`` (the
        short-axis slices' true world shifts, :func:`breath_hold_shifts`) and ``geometry`` (the
        drawn numbers, for reports).
    """
    rng = np.random.default_rng(int(seed) + 1000)
    ed = end_diastole()
    wall = float(rng.uniform(6.0, 12.0))
    a, b, c = ed.endo
    ph = replace(ed, epi=(a + wall, b + wall, c + 0.8 * wall), base_tilt_deg=float(rng.uniform(15.0, 30.0)),
                 base_tilt_azimuth_deg=float(rng.uniform(-180.0, 180.0)), notch_mm=float(rng.uniform(3.0, 8.0)),
                 notch_azimuth_deg=float(rng.uniform(20.0, 70.0)))
    n = int(rng.integers(6, 13))
    length = ph.base_height + ph.epi[2]
    spacing = float(np.clip((length - 12.0) / (n - 1), 8.0, 18.0))
    pixel = float(rng.uniform(1.4, 1.8))
    tilt = float(rng.uniform(2.0, 8.0))
    extra = 0 if sax_above_mm is None else max(0, int(np.ceil((float(sax_above_mm) + 6.0) / spacing)))
    sax = sax_stack(ph, n_slices=n + extra, slice_spacing=spacing, pixel=pixel, tilt_deg=tilt, fov=140.0,
                    top_mm=-6.0 + extra * spacing, shift_mm=shift_mm, seed=seed)
    shifts = breath_hold_shifts(ph, n + extra, shift_mm, seed=seed, tilt_deg=tilt)
    k = int(rng.integers(2, 6)) if lax is None else int(lax)
    views = ["4ch", "2ch", "3ch"][: min(k, 3)]
    lax_vols = [lax_slice(ph, v, pixel=pixel) for v in views]
    for j in range(k - len(views)):  # further radial planes at random angles
        ang = float(rng.uniform(0.0, 180.0))
        lax_vols.append(_radial_slice(ph, ang, pixel))
        views.append(f"radial{ang:.0f}")
    geometry = {"sax_planes": n + extra, "sax_spacing_mm": round(spacing, 2), "pixel_mm": round(pixel, 3),
                "stack_tilt_deg": round(tilt, 2), "lax_views": views, "wall_mm": round(wall, 2),
                "base_tilt_deg": round(ph.base_tilt_deg, 2), "notch_mm": round(ph.notch_mm, 2)}
    return {"phantom": ph, "sax": sax, "lax": lax_vols, "shifts": shifts, "geometry": geometry}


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


def write_sample_set(folder: str, n_slices: int = 5, seed: int = 0, force: bool = False) -> dict:
    """Write the shipped sample set: ED and ES sparse short-axis stacks, 4- and 2-chamber
    slices, the ED dense truth, and a cine (4-D) short-axis stack with 4- and 2-chamber cine
    slices of the dynamic phantom (:data:`CINE_SAMPLE`), as ``.nii.gz`` in ``folder``.
    Returns name -> path."""
    os.makedirs(folder, exist_ok=True)
    ed = end_diastole()
    es = end_systole(ed)
    out = {}
    for name, vol in (
        ("ed_sax", sax_stack(ed, n_slices=n_slices, seed=seed)),
        ("ed_lax_4ch", lax_slice(ed, "4ch")),
        ("ed_lax_2ch", lax_slice(ed, "2ch")),
        ("es_sax", sax_stack(es, n_slices=n_slices, seed=seed)),
        ("es_lax_4ch", lax_slice(es, "4ch")),
        ("es_lax_2ch", lax_slice(es, "2ch")),
        ("ed_dense_truth", dense_stack(ed, spacing=(1.5, 1.5, 1.5))),
    ):
        path = os.path.join(folder, f"{name}.nii.gz")
        write_labels(path, vol.labels, vol.affine, force=force)
        out[name] = path
    from ..io.cine import write_cine

    cycle = cardiac_cycle(ed, CINE_SAMPLE["frames"])
    for name, frames in (("cine_sax", cine_stack(cycle, CINE_SAMPLE["slices"], CINE_SAMPLE["spacing_mm"])),
                         ("cine_lax_4ch", cine_lax(cycle, "4ch")), ("cine_lax_2ch", cine_lax(cycle, "2ch"))):
        path = os.path.join(folder, f"{name}.nii.gz")
        write_cine(path, frames, CINE_SAMPLE["time_step_ms"], force=force)
        out[name] = path
    return out


#: The shipped cine sample: frames of the dynamic phantom (:func:`cardiac_cycle`), short-axis
#: planes and their spacing, time between frames.
CINE_SAMPLE = {"frames": 12, "slices": 8, "spacing_mm": 10.0, "time_step_ms": 70.0}


def cohort_subject(seed: int, ef_range=(35.0, 70.0)) -> tuple:
    """A random subject: ED and ES phantoms of seeded size, pose and ejection fraction.

    Size 0.85-1.15 of the typical adult, the long axis tilted 20-50 degrees in a random
    direction, EF uniform in ``ef_range`` (percent; the radial contraction is solved for it
    at a longitudinal shortening of 10 %). Returns ``(ed, es, ef_pct)``.
    """
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis[2] = 0.0
    R = rotation_matrix(quaternion_from_axis_angle(axis / np.linalg.norm(axis), np.radians(rng.uniform(20, 50))))
    ed = end_diastole(rotation=R, centre=rng.uniform(-20, 20, 3), scale=float(rng.uniform(0.85, 1.15)))
    target = float(rng.uniform(*ef_range))
    lo, hi = 0.3, 1.0
    for _ in range(60):  # EF falls as the radial factor grows
        mid = 0.5 * (lo + hi)
        ef = 100.0 * (1.0 - end_systole(ed, radial=mid, longitudinal=0.9).cavity_volume_ml / ed.cavity_volume_ml)
        lo, hi = (mid, hi) if ef > target else (lo, mid)
    es = end_systole(ed, radial=0.5 * (lo + hi), longitudinal=0.9)
    return ed, es, 100.0 * (1.0 - es.cavity_volume_ml / ed.cavity_volume_ml)


def write_phantom_cohort(folder: str, n_subjects: int, seed: int = 0, n_slices: int = 8, lax: bool = True) -> dict:
    """A synthetic UK-Biobank-style cohort: ``folder/IDnnnn/seg_sa_ED.nii.gz``, ``seg_sa_ES.nii.gz``
    (short-axis stacks, 10 mm apart) and, with ``lax``, ``seg_la_2ch_ED.nii.gz``-style long-axis slices.

    Labels follow UK Biobank (1 cavity, 2 myocardium, 3 RV). Returns ``{subject: (ed, es,
    ef_pct)}``, the truth of every subject (see :func:`cohort_subject`).
    """
    os.makedirs(folder, exist_ok=True)
    ukbb = {"cavity": 1, "myocardium": 2, "rv": 3}
    truth = {}
    for k in range(int(n_subjects)):
        name = f"ID{k + 1:04d}"
        ed, es, ef = cohort_subject(seed * 1000 + k)
        sub = os.path.join(folder, name)
        os.makedirs(sub, exist_ok=True)
        for phase, ph in (("ED", ed), ("ES", es)):
            images = {f"seg_sa_{phase}": sax_stack(ph, n_slices=n_slices, slice_spacing=10.0, seed=k)}
            if lax:
                images.update({f"seg_la_{v}_{phase}": lax_slice(ph, v) for v in ("2ch", "4ch")})
            for fname, v in images.items():
                lab = v.labels.copy()
                for key, val in ukbb.items():  # the phantoms' own values are the same convention
                    lab[v.labels == LABELS[key]] = val
                write_labels(os.path.join(sub, f"{fname}.nii.gz"), lab, v.affine, force=True)
        truth[name] = (ed, es, ef)
    return truth
