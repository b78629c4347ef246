"""The phantom in motion: end-systole, a cardiac cycle of frames, the exact strains and surface motion."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..._validate import as_choice, as_int_in_range
from ..template import spheroid_cap_volume
from .shape import Phantom

__all__ = ["end_systole", "contraction", "cardiac_cycle", "cycle_strains", "surface_motion"]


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
