"""Rule-based myocardial fibres (Bayer, Blake, Plank and Trayanova 2012, "LDRB"), per element.

In every tetrahedron, from the gradients of the transmural field ``phi`` and the apicobasal field
``psi`` (:mod:`meshrecon.volume.coordinates`):

* ``e_t = grad phi / |grad phi|`` (transmural, endocardium to epicardium);
* ``e_l``: ``grad psi`` less its ``e_t`` part, normalised (longitudinal, apex to base);
* ``e_c = e_l x e_t`` (circumferential; counter-clockwise seen from the base);
* the fibre ``f = cos(alpha) e_c + sin(alpha) e_l``, the helix angle ``alpha`` varying linearly
  through the wall, ``alpha_endo (1 - phi) + alpha_epi phi`` (``phi`` at the element);
* the sheet direction ``s``: ``e_t`` turned about ``f`` by the sheet angle ``beta`` (linear from
  ``beta_endo`` to ``beta_epi``), and the sheet normal ``n = f x s``.

This is the LV part of the rule (one ventricle: no septal blending of two transmural fields).
``(f, s, n)`` is orthonormal and right-handed in every element.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Fibres", "ldrb_fibres", "helix_angles", "local_frames"]


@dataclass
class Fibres:
    """Per element unit fibre ``f``, sheet ``s`` and sheet-normal ``n`` ``(m, 3)``, and the angles used."""

    f: np.ndarray
    s: np.ndarray
    n: np.ndarray
    helix_deg: np.ndarray
    sheet_deg: np.ndarray


def _unit(v, what):
    norm = np.linalg.norm(v, axis=1, keepdims=True)
    bad = int(np.count_nonzero(norm[:, 0] < 1e-12))
    if bad:
        raise ValueError(f"fibres: the {what} gradient vanishes in {bad} element(s); the coordinates are degenerate")
    return v / norm


def local_frames(grad_phi, grad_psi, long_axis=None):
    """``(e_c, e_l, e_t)`` per element from the two gradients (the rule's local basis).

    Where ``grad psi`` is (nearly) transmural, at the apex where the longitudinal direction is
    undefined, ``e_l`` is the ``long_axis`` (world, apex to base) less its transmural part
    instead, and at the pole itself any direction across ``e_t``.
    """
    e_t = _unit(np.asarray(grad_phi, float), "transmural")
    g = np.asarray(grad_psi, float)
    along = g - np.sum(g * e_t, axis=1, keepdims=True) * e_t
    weak = np.linalg.norm(along, axis=1) <= 1e-3 * np.linalg.norm(g, axis=1)
    if weak.any():
        axis = np.array([0.0, 0.0, 1.0]) if long_axis is None else np.asarray(long_axis, float)
        a = np.broadcast_to(axis / np.linalg.norm(axis), (int(weak.sum()), 3))
        t = e_t[weak]
        proj = a - np.sum(a * t, axis=1, keepdims=True) * t
        pole = np.linalg.norm(proj, axis=1) < 1e-6
        if pole.any():
            other = np.where(np.abs(t[pole, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
            proj[pole] = np.cross(t[pole], other)
        along[weak] = proj
    e_l = _unit(along, "apicobasal")
    e_c = np.cross(e_l, e_t)
    return e_c, e_l, e_t


def ldrb_fibres(grad_phi, grad_psi, phi_element, alpha_endo: float = 60.0, alpha_epi: float = -60.0,
                beta_endo: float = 0.0, beta_epi: float = 0.0, long_axis=None) -> Fibres:
    """Fibres, sheets and sheet normals of every element (angles in degrees).

    Parameters
    ----------
    grad_phi, grad_psi : (m, 3)
        Element gradients of the transmural and apicobasal fields.
    phi_element : (m,)
        The transmural coordinate of each element (its nodes' mean).
    alpha_endo, alpha_epi : float
        Helix angle at the endocardium and at the epicardium (Bayer's defaults 60 and -60).
    beta_endo, beta_epi : float
        Sheet angle at the endocardium and the epicardium (default 0: sheets transmural).
    long_axis : (3,), optional
        World long axis (apex to base), the fallback of :func:`local_frames` at the apex.
    """
    for name, v in (("--alpha-endo", alpha_endo), ("--alpha-epi", alpha_epi), ("--beta-endo", beta_endo),
                    ("--beta-epi", beta_epi)):
        if not (np.isfinite(v) and -90.0 <= v <= 90.0):
            raise ValueError(f"{name}: expected an angle in degrees within -90..90, got {v!r}")
    e_c, e_l, e_t = local_frames(grad_phi, grad_psi, long_axis)
    p = np.clip(np.asarray(phi_element, float), 0.0, 1.0)
    alpha = alpha_endo * (1.0 - p) + alpha_epi * p
    beta = beta_endo * (1.0 - p) + beta_epi * p
    a, b = np.radians(alpha)[:, None], np.radians(beta)[:, None]
    f = np.cos(a) * e_c + np.sin(a) * e_l
    # e_t is orthogonal to f (f lies in the e_c, e_l plane): turn it about f by beta
    s = np.cos(b) * e_t + np.sin(b) * np.cross(f, e_t)
    n = np.cross(f, s)
    return Fibres(f=f, s=s, n=n, helix_deg=alpha, sheet_deg=beta)


def helix_angles(f, e_c, e_l, e_t=None) -> np.ndarray:
    """Helix angle (degrees, -90..90) of fibres ``f`` in the local frames: the angle of ``f``'s
    projection on the wall's tangent plane from ``e_c`` towards ``e_l`` (a fibre has no sign)."""
    f = np.asarray(f, float)
    a = np.degrees(np.arctan2(np.sum(f * e_l, axis=1), np.sum(f * e_c, axis=1)))
    return (a + 90.0) % 180.0 - 90.0
