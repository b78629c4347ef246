"""Terms of the biventricular fit: the RV cavity kept outside the LV.

The RV endocardium's septal part lies on the LV's epicardium; nothing in the RV cavity's
labels stops it from sinking into the septum where a plane does not cut. The penalty on the
RV vertices inside the LV's closed outer surface (epicardium and basal cap) keeps the two
apart while the LV is held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..dvs.closest import signed_closest_points

__all__ = ["separation_penalty", "SeparationTerm", "SEPARATION_WEIGHT"]

#: Weight of the separation penalty in the RV fit: a vertex 1 mm inside the LV costs as much as
#: one point in ``1 / SEPARATION_WEIGHT`` of the soft Dice.
SEPARATION_WEIGHT = 1.0


def separation_penalty(P, V, F, margin: float = 0.0, scale: float = 1.0):
    """Mean squared depth (in ``scale`` mm) of the points ``P`` inside the closed surface ``(V, F)``.

    Parameters
    ----------
    P : (n, 3) float ndarray
        Points (mm), e.g. the RV endocardium's vertices.
    V, F : the closed, outward surface that they must stay out of (held: no gradient to it).
    margin : float
        Points closer than ``margin`` mm outside also count.
    scale : float
        Depth unit (mm).

    Returns
    -------
    value : float
    dP : (n, 3) float ndarray

    Notes
    -----
    With ``s_i`` the signed distance of ``P_i`` (negative inside) and ``c_i`` its closest point on
    the surface, ``f = (1/n) sum_i relu(m - s_i)^2 / scale^2`` and, away from the surface's
    medial axis, ``ds_i/dP_i = (P_i - c_i) / s_i`` (the unit vector away from the surface), so
    ``df/dP_i = -(2/n) relu(m - s_i) / scale^2 * (P_i - c_i) / s_i``.
    """
    P = np.asarray(P, float)
    cp, inside = signed_closest_points(P, V, F)
    s, c = np.where(inside, -cp.distance, cp.distance), cp.points
    depth = np.maximum(margin - s, 0.0)
    n = P.shape[0]
    value = float(np.sum(depth**2)) / (n * scale**2)
    dP = np.zeros_like(P)
    on = depth > 0
    safe = np.where(np.abs(s[on]) > 1e-12, s[on], 1e-12)
    dP[on] = (-2.0 / (n * scale**2)) * depth[on, None] * (P[on] - c[on]) / safe[:, None]
    return value, dP


@dataclass(frozen=True)
class SeparationTerm:
    """``weight *`` :func:`separation_penalty` of the vertices ``V[idx]`` outside the held surface ``(Vo, Fo)``.

    ``idx``: the vertices that can reach the surface (the RV template's :attr:`~meshrecon.biv.template.BivTemplate.contact`
    vertices); None: all.
    """

    Vo: np.ndarray
    Fo: np.ndarray
    weight: float = SEPARATION_WEIGHT
    margin: float = 0.0
    idx: np.ndarray | None = None
    reads = ("V",)

    def __call__(self, state):
        V = state["V"]
        if self.idx is None:
            value, dV = separation_penalty(V, self.Vo, self.Fo, self.margin)
            return self.weight * value, {"V": self.weight * dV}
        value, dP = separation_penalty(V[self.idx], self.Vo, self.Fo, self.margin)
        dV = np.zeros_like(V)
        dV[self.idx] = dP
        return self.weight * value, {"V": self.weight * dV}
