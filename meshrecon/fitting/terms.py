"""Auxiliary differentiable terms on mesh vertices: thickness, volume, Chamfer, regularisers.

Every term has the house shape ``value, dV = term(V, ..., pre)``.
"""

from __future__ import annotations

import itertools

from dataclasses import dataclass

import numpy as np

from .._validate import as_finite_array, as_mesh, as_positive_float
from ..dvs.closest import closest_on_triangles, closest_points, scatter_barycentric
from ..geometry import edge_lengths, edge_lengths_vjp, enclosed_volume, enclosed_volume_vjp, mesh_edges
from ..geometry.angles import triangle_angles, triangle_angles_vjp
from ..ghd.laplacian import unweighted_laplacian
from ..lv.template import REGION_ENDO, REGION_EPI, CavityPre, Template, cavity_precompute

__all__ = [
    "THICKNESS_TEMPERATURE_MM",
    "ThicknessPre",
    "thickness_precompute",
    "wall_thickness",
    "thickness_penalty",
    "closest_thickness",
    "min_thickness_constraint",
    "volume_term",
    "cavity_volume",
    "cavity_volume_penalty",
    "chamfer_term",
    "laplacian_term",
    "edge_term",
    "QUALITY_RANGE_DEG",
    "angle_quality_penalty",
    "plane_height_penalty",
]

#: Corner angles a fit keeps its triangles within (degrees), a little inside the good-angle
#: ratio's [30, 120] so that the penalty acts before a triangle turns bad.
QUALITY_RANGE_DEG = (35.0, 110.0)


def _softplus(x):
    return np.logaddexp(0.0, x)


def _sigmoid(x):
    return 0.5 * (1.0 + np.tanh(0.5 * x))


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


def volume_term(V, F, target_ml: float, weight: float = 1.0):
    """``weight * ((vol - target) / target)^2`` of the enclosed volume (paper eq. 9)."""
    target = as_positive_float(target_ml, "target_ml") * 1000.0
    vol = enclosed_volume(V, F)
    r = (vol - target) / target
    return float(weight * r * r), enclosed_volume_vjp(V, F, 2.0 * weight * r / target)


def cavity_volume(V, template: Template, pre: CavityPre | None = None):
    """Cavity volume (mm^3) of a fit with the template's connectivity, and its gradient.

    ``pre`` is the template's :func:`meshrecon.lv.template.cavity_precompute` (built here
    if not given; a fit builds it once).
    """
    pre = cavity_precompute(template) if pre is None else pre
    Vc = pre.vertices(np.asarray(V, float))
    vol = enclosed_volume(Vc, pre.faces)
    return vol, pre.vertices_vjp(enclosed_volume_vjp(Vc, pre.faces), np.shape(V)[0])


def cavity_volume_penalty(V, template: Template, bounds_ml, weight: float = 1.0, pre: CavityPre | None = None):
    """``weight * e^2`` with ``e`` the relative excess of the cavity volume outside ``bounds_ml``.

    ``e = (low - vol) / low`` below the band, ``(vol - high) / high`` above it, 0 inside:
    a soft version of the MMA constraints ``low <= vol <= high`` (continuously
    differentiable; its gradient vanishes inside the band).
    """
    lo, hi = (1000.0 * float(b) for b in bounds_ml)
    vol, vg = cavity_volume(V, template, pre)
    if lo <= vol <= hi:
        return 0.0, np.zeros_like(vg)
    e, de = ((lo - vol) / lo, -1.0 / lo) if vol < lo else ((vol - hi) / hi, 1.0 / hi)
    return float(weight * e * e), (2.0 * weight * e * de) * vg


def chamfer_term(V, F, target_points, target_V, target_F):
    """Symmetric squared Chamfer distance (paper eq. 12) between the mesh and a target.

    ``mean_v d(v, target)^2 + mean_y d(y, mesh)^2`` with ``v`` the mesh vertices and
    ``y`` points sampled on the target (``target_points``). Distances to surfaces use
    libigl's AABB closest points; gradients follow the envelope theorem.
    """
    V, F = as_mesh(V, F)
    Y = as_finite_array(target_points, "target_points", shape=(None, 3))
    TV, TF = as_mesh(target_V, target_F, "target_V", "target_F")
    to_target = closest_points(V, TV, TF)
    g = 2.0 * (V - to_target.points) / V.shape[0]
    to_mesh = closest_points(Y, V, F)
    g += scatter_barycentric(to_mesh, -2.0 * (Y - to_mesh.points) / Y.shape[0], V.shape[0])  # d |y - c|^2 / dc
    return float(np.mean(to_target.distance**2) + np.mean(to_mesh.distance**2)), g


def laplacian_term(V, F, V0=None, weight: float = 1.0, L=None):
    """``weight * |L (V - V0)|^2 / n`` with the unweighted graph Laplacian: smoothness of a
    displacement field (the vertex-wise baseline's regulariser). ``L`` is that Laplacian
    if already built (a fit builds it once)."""
    V, F = as_mesh(V, F)
    D = V if V0 is None else V - as_finite_array(V0, "V0", shape=V.shape)
    L = unweighted_laplacian(F, V.shape[0]) if L is None else L
    LD = L @ D
    n = V.shape[0]
    return float(weight * np.sum(LD * LD) / n), (2.0 * weight / n) * (L.T @ LD)


def edge_term(V, F, rest_lengths, weight: float = 1.0):
    """``weight * mean(((l - l0) / l0)^2)`` over the mesh edges."""
    V, F = as_mesh(V, F)
    l0 = as_finite_array(rest_lengths, "rest_lengths", shape=(mesh_edges(F, V.shape[0]).shape[0],))
    ell = edge_lengths(V, F)
    r = (ell - l0) / l0
    k = ell.size
    return float(weight * np.mean(r * r)), edge_lengths_vjp(V, F, 2.0 * weight * r / (l0 * k))


def angle_quality_penalty(V, F, range_deg=QUALITY_RANGE_DEG, weight: float = 1.0):
    """Triangle quality: ``weight / m * sum over corners of hinge(lo - theta)^2 + hinge(theta - hi)^2``.

    Zero while every corner angle ``theta`` (radians) of the ``m`` triangles lies in ``range_deg``;
    a smooth (C1) push back inside otherwise. More GHD modes follow real anatomy further but let
    some triangles shear (on a real patient's base the good-angle ratio fell to 0.89 with 100
    modes): this term keeps them good without holding the shape.

    Notes
    -----
    ``d value / d theta = weight / m * (2 hinge(theta - hi) - 2 hinge(lo - theta))``, pulled back
    to the vertices by :func:`meshrecon.geometry.angles.triangle_angles_vjp`.
    """
    lo, hi = np.radians(np.asarray(range_deg, float))
    theta = triangle_angles(V, F)
    a = np.maximum(lo - theta, 0.0)
    b = np.maximum(theta - hi, 0.0)
    m = max(1, np.shape(F)[0])
    value = weight * float(np.sum(a * a) + np.sum(b * b)) / m
    return value, triangle_angles_vjp(V, F, weight * (2.0 * b - 2.0 * a) / m)


def plane_height_penalty(V, idx, centre, normal, sigma_mm: float, weight: float = 1.0):
    """Gaussian prior on the mean height of the vertices ``idx`` above a plane.

    ``h = mean_i (V_i - centre) . n`` (mm, ``n`` the plane's unit normal) and
    ``value = weight * h^2 / sigma^2``; ``dV_i = 2 weight h / sigma^2 * n / |idx|`` on ``idx``, 0 elsewhere.
    """
    V = as_finite_array(V, "V", shape=(None, 3))
    idx = np.asarray(idx, np.int64)
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    sigma = as_positive_float(sigma_mm, "sigma_mm")
    h = float(np.mean((V[idx] - np.asarray(centre, float)) @ n))
    k = weight / sigma**2
    g = np.zeros_like(V)
    np.add.at(g, idx, (2.0 * k * h / idx.size) * n)
    return k * h * h, g
