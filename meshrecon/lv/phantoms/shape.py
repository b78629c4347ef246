"""The analytic LV phantom: its shape in its own frame, its pose, its labels and exact volumes."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..._validate import as_positive_float
from ...ghd.rotation import quaternion_from_axis_angle, rotation_matrix
from ..template import spheroid_cap_volume

__all__ = ["LABELS", "Phantom", "end_diastole"]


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

        The least-squares plane through them is what :func:`meshrecon.fitting.base_rim.rim_normal`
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
