"""Wall thickness (paper eq. 6): the smooth thickness, its minimum as a penalty or an MMA constraint.

The math (``value, dV = f(V, pre, ...)``) and the stage terms built on it
(:class:`ThicknessTerm`, :class:`MinThicknessConstraint`): with L-BFGS the minimum is a penalty in
every stage; with MMA it is a real constraint of every stage with free modes that starts feasible, a
penalty of one that does not, and the similarity's stage (run by L-BFGS) has neither.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from ..._validate import as_finite_array, as_positive_float
from ...dvs.closest import closest_on_triangles, closest_points
from ...geometry.vertices import largest_displacement
from ...lv.template import REGION_ENDO, REGION_EPI, Template

__all__ = ["THICKNESS_TEMPERATURE_MM", "THICKNESS_SOFTNESS_MM", "ThicknessPre", "thickness_precompute", "wall_thickness",
           "thickness_penalty", "closest_thickness", "min_thickness_constraint", "ThicknessTerm",
           "MinThicknessConstraint"]

#: Softness (mm) of the minimum-thickness penalty's hinge in a fit.
THICKNESS_SOFTNESS_MM = 0.5


@dataclass(frozen=True)
class ThicknessPre:
    """Which vertices are measured and which faces they are measured to."""

    query: np.ndarray  # endocardial vertex indices
    faces: np.ndarray  # epicardial faces (indices into V)


def thickness_precompute(template: Template) -> ThicknessPre:
    """Thickness is measured from each endocardial vertex to the epicardial surface."""
    if template.vertex_regions is None or template.face_regions is None:
        raise ValueError(f"template {template.name!r}: thickness needs vertex and face regions")
    q = np.flatnonzero(template.vertex_regions == REGION_ENDO)
    f = template.F[template.face_regions == REGION_EPI]
    if q.size == 0 or f.size == 0:
        raise ValueError(f"template {template.name!r}: has no endocardium or no epicardium")
    return ThicknessPre(query=q, faces=np.ascontiguousarray(f))

#: Temperature (mm) of the soft minimum over epicardial faces in :func:`wall_thickness`.
THICKNESS_TEMPERATURE_MM = 0.1

#: Faces farther than the nearest by more than this many temperatures carry weights below
#: exp(-30) ~ 1e-13 and are left out.
_SOFTMIN_CUTOFF = 30.0


def wall_thickness(V, pre: ThicknessPre, temperature_mm: float = THICKNESS_TEMPERATURE_MM):
    """Wall thickness at the endocardial vertices and its VJP (paper eq. 6), smooth.

    The paper's thickness at ``q`` is the distance to the closest point of the opposite
    surface; the template's regions say which surface is opposite (the epicardium), so no
    normal-consistency search is needed. The distance to the *closest* face has a kink
    wherever two faces are equally close, and the symmetric template has such ties exactly
    where fits start; so the thickness is a Boltzmann soft minimum of the distances
    ``d_f`` to the nearby epicardial faces ``f``:

        t = sum_f w_f d_f,   w_f = exp(-d_f / T) / sum_g exp(-d_g / T).

    ``min_f d_f <= t <= min_f d_f + O(T)``: the thickness in mm, to within the temperature
    ``T`` (default :data:`THICKNESS_TEMPERATURE_MM`). Each ``d_f`` (distance to a triangle)
    is continuously differentiable off the triangle, so ``t`` is too.

    Notes
    -----
    ``dt/dd_f = w_f (1 - (d_f - t) / T)``. By the envelope theorem, ``dd_f/dq = u_f`` and
    ``dd_f/dx_j = -b_j u_f`` for the vertices ``x_j`` of face ``f`` with barycentric
    coordinates ``b`` of the closest point ``p_f``, ``u_f = (q - p_f) / |q - p_f|``. Faces
    with ``d_f > min d + 30 T`` (weights below 1e-13) are left out.

    Returns
    -------
    t : (k,) ndarray, mm
    vjp : callable, ``(k,) -> (n, 3)``
    """
    from scipy.spatial import cKDTree

    V = as_finite_array(V, "V", shape=(None, 3))
    T = as_positive_float(temperature_mm, "temperature_mm")
    Q = V[pre.query]
    k, n = Q.shape[0], V.shape[0]
    d_near = closest_points(Q, V, pre.faces).distance
    tri = V[pre.faces]
    centre = tri.mean(axis=1)
    reach = np.sqrt(np.einsum("fkj,fkj->fk", tri - centre[:, None], tri - centre[:, None]).max(axis=1))
    window = _SOFTMIN_CUTOFF * T
    lists = cKDTree(centre).query_ball_point(Q, d_near + window + float(reach.max()))
    qi = np.repeat(np.arange(k), [len(x) for x in lists])
    fi = np.fromiter(itertools.chain.from_iterable(lists), dtype=np.int64, count=qi.size)
    # |q - centre| - reach is a lower bound of the distance to the face: drop those that cannot count
    off = Q[qi] - centre[fi]
    near = np.sqrt(np.einsum("ij,ij->i", off, off)) - reach[fi] <= d_near[qi] + window
    qi, fi = qi[near], fi[near]
    cp, bary = closest_on_triangles(Q[qi], tri[fi, 0], tri[fi, 1], tri[fi, 2])
    diff = Q[qi] - cp
    d = np.sqrt(np.einsum("ij,ij->i", diff, diff))
    keep = d <= d_near[qi] + window
    qi, fi, bary, diff, d = qi[keep], fi[keep], bary[keep], diff[keep], d[keep]
    e = np.exp(-(d - d_near[qi]) / T)
    w = e / np.bincount(qi, weights=e, minlength=k)[qi]
    t = np.bincount(qi, weights=w * d, minlength=k)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(d[:, None] > 0, diff / d[:, None], 0.0)
    dt_dd = w * (1.0 - (d - t[qi]) / T)
    corners = pre.faces[fi]

    def vjp(g):
        g = as_finite_array(g, "g", shape=t.shape)
        G = (g[qi] * dt_dd)[:, None] * u  # cotangent of each pair's closest-point offset
        out = np.zeros((n, 3))
        for c in range(3):
            out[:, c] = np.bincount(pre.query[qi], weights=G[:, c], minlength=n)
            for j in range(3):
                out[:, c] -= np.bincount(corners[:, j], weights=bary[:, j] * G[:, c], minlength=n)
        return out

    return t, vjp


def _smooth_hinge(z):
    """``0`` for ``z <= -1``, ``(z + 1)^2 / 4`` between, ``z`` for ``z >= 1``: a hinge with a continuous
    slope, and exactly zero (value and slope) below ``-1``. Returns the value and the slope."""
    value = np.where(z <= -1.0, 0.0, np.where(z >= 1.0, z, 0.25 * (z + 1.0) ** 2))
    slope = np.where(z <= -1.0, 0.0, np.where(z >= 1.0, 1.0, 0.5 * (z + 1.0)))
    return value, slope


def thickness_penalty(V, pre: ThicknessPre, min_mm: float = 4.0, softness_mm: float = 0.5,
                      temperature_mm: float = THICKNESS_TEMPERATURE_MM, d_near=None):
    """Mean smooth hinge ``s h((t_min - t) / s)`` over the endocardial vertices.

    The paper penalises apical thickness below 4 mm (section 3.2). ``h`` is zero for
    ``t >= t_min + s``, quadratic over the ``2 s`` around ``t_min`` and linear below
    (:func:`_smooth_hinge`: continuous value and slope). ``t`` is the smooth
    :func:`wall_thickness` (soft minimum at ``temperature_mm``).

    Since the soft thickness is at least the distance to the closest epicardial face, a vertex
    whose closest-face distance is ``t_min + s`` or more contributes exactly zero: only the
    others (none, for most of a fit) go through the soft minimum, which costs most of the term.
    ``d_near``: those closest-face distances (:func:`closest_thickness`), if already known.
    """
    min_mm = as_positive_float(min_mm, "min_mm")
    s = as_positive_float(softness_mm, "softness_mm")
    V = as_finite_array(V, "V", shape=(None, 3))
    if d_near is None:
        d_near = closest_thickness(V, pre)
    return _thickness_penalty(V, pre, min_mm, s, temperature_mm, d_near)


def closest_thickness(V, pre: ThicknessPre) -> np.ndarray:
    """Distance (mm) of every endocardial vertex to the closest epicardial face: a lower bound of the
    soft :func:`wall_thickness`."""
    return closest_points(V[pre.query], V, pre.faces).distance


def _thickness_penalty(V, pre, min_mm, s, temperature_mm, d_near):
    k = pre.query.size
    active = d_near < min_mm + s
    if not active.any():
        return 0.0, np.zeros_like(V)
    t, vjp = wall_thickness(V, ThicknessPre(pre.query[active], pre.faces), temperature_mm)
    h, dh = _smooth_hinge((min_mm - t) / s)
    return float(s * np.sum(h) / k), vjp(-dh / k)


def min_thickness_constraint(V, pre: ThicknessPre, min_mm: float = 4.0, sharpness_mm: float = 0.25,
                             temperature_mm: float = THICKNESS_TEMPERATURE_MM):
    """``c = t_min - softmin(t) <= 0``: a smooth minimum thickness constraint (for MMA).

    ``softmin(t) = -k log sum exp(-t / k)`` with ``k = sharpness_mm`` is at most the true
    minimum, so the constraint is conservative.
    """
    k = as_positive_float(sharpness_mm, "sharpness_mm")
    t, vjp = wall_thickness(V, pre, temperature_mm)
    z = -t / k
    m = z.max()
    lse = m + np.log(np.sum(np.exp(z - m)))
    softmin = -k * lse
    w = np.exp(z - lse)  # d softmin / dt
    return float(min_mm - softmin), vjp(-w)


@dataclass(frozen=True)
class ThicknessTerm:
    """``weight *`` :func:`meshrecon.fitting.terms.thickness_penalty` (minimum wall thickness, eq. 6).

    The penalty is exactly zero while every endocardial vertex is ``min_mm + softness`` or more
    from the epicardium. The term remembers the smallest such distance at a reference mesh;
    while the mesh has moved by at most ``delta`` since, every distance has shrunk by at most
    ``2 delta`` (both surfaces moved), so if the smallest minus ``2 delta`` still clears the
    margin, the value and gradient are zero without a search. Otherwise it searches, and the
    current mesh becomes the reference.
    """

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
    min_mm: float
    weight: float
    _ref: dict = field(default_factory=dict, compare=False, repr=False)
    reads = ("V",)

    def __call__(self, state):
        V = state["V"]
        ref, clear = self._ref, self.min_mm + THICKNESS_SOFTNESS_MM
        if ref and ref["V"].shape == V.shape:
            delta = largest_displacement(V, ref["V"])
            if ref["d_min"] - 2.0 * delta >= clear:
                return 0.0, {"V": np.zeros_like(V)}
        d_near = closest_thickness(V, self.pre.thickness)
        ref.update(V=np.array(V, copy=True), d_min=float(d_near.min()))
        v, g = thickness_penalty(V, self.pre.thickness, self.min_mm, THICKNESS_SOFTNESS_MM, d_near=d_near)
        return self.weight * v, {"V": self.weight * g}


@dataclass(frozen=True)
class MinThicknessConstraint:
    """``t_min - softmin(thickness) <= 0`` (:func:`meshrecon.fitting.terms.min_thickness_constraint`)."""

    pre: object  # the fit's TemplatePre (meshrecon.fitting.precompute)
    min_mm: float
    reads = ("V",)

    @property
    def name(self) -> str:
        return f"min_thickness>={self.min_mm:g}mm"

    def __call__(self, state):
        v, g = min_thickness_constraint(state["V"], self.pre.thickness, self.min_mm)
        return v, {"V": g}


def thickness_terms(ctx):
    """The stage's minimum-thickness penalty or constraint (:meth:`~meshrecon.fitting.stages.StageContext.bound`);
    none without a thickness precompute or with ``thickness_mm`` 0."""
    pre, options = ctx.pre, ctx.options
    if pre.thickness is None or options.thickness_mm <= 0:
        return [], []
    return ctx.bound([MinThicknessConstraint(pre, options.thickness_mm)],
                     ThicknessTerm(pre, options.thickness_mm, options.thickness_weight))
