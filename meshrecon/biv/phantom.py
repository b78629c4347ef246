"""A biventricular phantom: the analytic LV of :mod:`meshrecon.lv.phantoms` and an RV cavity beside it.

The RV cavity is the part of an ellipsoid on the septal side that lies outside the LV's
epicardium (the two share the septum: the RV cavity starts where the LV wall ends) and under
the LV's base surface (tilted or notched with it). Its labels are the RV cavity only, as in the
UK Biobank, ACDC and M&Ms segmentations: the thin RV free wall carries no label.

Every slicing function of :mod:`meshrecon.lv.phantoms` (``sax_stack``, ``lax_slice``,
``dense_stack``) takes a :class:`BivPhantom`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..lv.phantoms import LABELS, Phantom, contraction, end_diastole, end_systole

__all__ = ["BivPhantom", "biv_phantom", "biv_end_systole", "biv_cycle"]


@dataclass(frozen=True)
class BivPhantom(Phantom):
    """An analytic LV (:class:`~meshrecon.lv.phantoms.Phantom`) with an RV cavity beside it.

    Attributes
    ----------
    rv_centre : (3,) tuple
        Centre of the RV ellipsoid in the phantom frame (mm; ``+x`` septal, ``+z`` to the base).
    rv_axes : (3,) tuple
        Its semi-axes (mm).
    rv_wall_mm : float
        With a positive value, the RV free wall is labelled too (``labels["rv_myo"]``, default 4): the
        shell between the RV ellipsoid and the same ellipsoid grown by this much, outside the LV and
        under the base.
    """

    rv_centre: tuple = (31.0, 4.0, -12.0)
    rv_axes: tuple = (29.0, 37.0, 72.0)
    rv_wall_mm: float = 0.0

    def _rv(self, X, grow: float = 0.0) -> np.ndarray:
        c, a = np.asarray(self.rv_centre, float), np.asarray(self.rv_axes, float) + grow
        in_ellipsoid = np.sum(((X - c) / a) ** 2, axis=1) <= 1.0
        x, y, z = X[:, 0], X[:, 1], X[:, 2]
        e = self.epi
        outside_lv = (x / e[0]) ** 2 + (y / e[1]) ** 2 + ((z + self.base_height) / e[2]) ** 2 > 1.0
        below = z <= (0.0 if self.flat_base else self.base_height_at(x, y))
        return in_ellipsoid & outside_lv & below

    def labels_at(self, P: np.ndarray, labels: dict = LABELS) -> np.ndarray:
        """Label of each world point ``(N, 3)``: LV cavity, LV myocardium, RV cavity, else 0."""
        out = super().labels_at(P, labels)
        out[out == labels["rv"]] = 0  # the LV phantom's own RV blob gives way to the RV cavity
        X = self.to_local(P)
        rv = self._rv(X)
        out[rv] = labels["rv"]
        if self.rv_wall_mm > 0:
            out[self._rv(X, self.rv_wall_mm) & ~rv & (out == 0)] = labels.get("rv_myo", 4)
        return out

    def rv_volume_ml(self, step: float = 0.5) -> float:
        """The RV cavity's volume (ml) by the midpoint rule on a ``step`` mm grid (0.5 mm: within 0.2 %
        of the 0.25 mm grid's)."""
        c, a = np.asarray(self.rv_centre, float), np.asarray(self.rv_axes, float)
        lo, hi = c - a, c + a
        xs = np.arange(lo[0] + step / 2, hi[0], step)
        ys = np.arange(lo[1] + step / 2, hi[1], step)
        total = 0
        for z in np.arange(lo[2] + step / 2, hi[2], step):
            X, Y = np.meshgrid(xs, ys, indexing="ij")
            pts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z)], axis=1)
            total += int(self._rv(pts).sum())
        return total * step**3 / 1000.0


def biv_phantom(rotation=None, centre=None, base_tilt_deg: float = 12.0, base_tilt_azimuth_deg: float = 180.0,
                **rv) -> BivPhantom:
    """The end-diastolic LV phantom (:func:`~meshrecon.lv.phantoms.end_diastole`) with an RV cavity.

    The base is tilted by ``base_tilt_deg``, rising towards ``base_tilt_azimuth_deg`` (degrees from
    the septal axis; by default the lateral wall: the RV's side of the base lies lower, as the
    tricuspid annulus lies apical to the mitral one). ``rv``: ``rv_centre``, ``rv_axes``.
    """
    lv = end_diastole(rotation=rotation, centre=centre)
    fields = {k: getattr(lv, k) for k in lv.__dataclass_fields__}
    fields.update(base_tilt_deg=float(base_tilt_deg), base_tilt_azimuth_deg=float(base_tilt_azimuth_deg), **rv)
    return BivPhantom(**fields)


def biv_end_systole(ed: BivPhantom, radial: float = 0.72, longitudinal: float = 0.88, rv_radial: float = 0.78,
                    rv_longitudinal: float = 0.9) -> BivPhantom:
    """The same heart at end-systole: the LV as :func:`~meshrecon.lv.phantoms.end_systole`, the RV
    ellipsoid shrunk by ``rv_radial`` across and ``rv_longitudinal`` along the axis, its centre drawn
    in with the LV's epicardium (so the RV stays against the septum) and down with the base."""
    es = end_systole(ed, radial, longitudinal)
    k = es.epi[0] / ed.epi[0]
    (cx, cy, cz), (ax, ay, az) = ed.rv_centre, ed.rv_axes
    # the RV's septal edge (its centre less its x semi-axis) moves in with the LV's epicardium
    return replace(es, rv_centre=(k * (cx - ax) + ax * rv_radial, cy * rv_radial, cz * rv_longitudinal),
                   rv_axes=(ax * rv_radial, ay * rv_radial, az * rv_longitudinal))


def biv_cycle(ed: BivPhantom, n_frames: int = 25, es_fraction: float = 0.35, **factors) -> list:
    """A dynamic biventricular phantom: frame ``k`` is :func:`biv_end_systole` of ``ed`` with every
    factor scaled by :func:`~meshrecon.lv.phantoms.contraction` of its phase (frame 0 at ED)."""
    f0 = dict(radial=0.72, longitudinal=0.88, rv_radial=0.78, rv_longitudinal=0.9)
    f0.update(factors)
    out = []
    for k in range(int(n_frames)):
        c = contraction(k / n_frames, es_fraction)
        ph = biv_end_systole(ed, **{n: 1.0 - c * (1.0 - v) for n, v in f0.items()}) if c > 0 else ed
        out.append(replace(ph, phase=f"frame {k}"))
    return out
