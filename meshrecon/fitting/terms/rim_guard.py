"""The basal rim's guard: the top of the endocardium kept on the cavity side of the rim's faces.

Where a fit pulls the basal rim down on one side (an outflow tract, a septum higher than the free
wall) while the wall just below it bulges out, the endocardium's top rings can pass through the
rim's faces: the mesh intersects itself (on the real patient's 25-frame cine, frames 11 and 12
did, 5 and 8 face pairs, every pair a rim face and an endocardial face of the two rings below the
endocardial circle). Neither the wall thickness (endocardium to epicardium) nor the triangles'
angles see it. This term does: every endocardial vertex within :data:`GUARD_DEPTH_MM` below the
rim (in the template) is paired with the rim faces at its angle, and its signed distance to each
face's plane, along the face's outward normal, is held below ``-margin``. A zero hinge until then:
a fit that does not fold is not changed by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.faces import face_centroids, face_centroids_vjp, face_normals, face_normals_vjp
from ...lv.regions import REGION_BASE, REGION_ENDO
from ..base_rim import template_axes

__all__ = ["GUARD_DEPTH_MM", "GUARD_MARGIN_MM", "RimGuardPre", "rim_guard_precompute",
           "rim_guard_penalty", "RimGuardTerm"]

#: Depth below the rim (template mm) of the endocardial vertices guarded: the two rings below the
#: endocardial circle at the default 2 000 faces (5.3 mm apart), three at 4 000.
GUARD_DEPTH_MM = 11.0
#: How far below a rim face's plane a guarded vertex is held (mm): the hinge starts there. (The weight is
#: ``FitOptions.rim_guard_weight``: 0.01 per mm^2, so 1 mm past the margin costs a Dice point.)
GUARD_MARGIN_MM = 1.0


@dataclass(frozen=True)
class RimGuardPre:
    """The guard's pairs: ``vertices[p]`` (guarded endocardial vertex) and ``faces[p]`` (row of ``F``, a rim
    face at its angle); ``rim_faces`` the distinct faces of the pairs and ``pair_face[p]`` the index of
    ``faces[p]`` among them (each face's normal is computed once per evaluation)."""

    vertices: np.ndarray
    faces: np.ndarray
    rim_faces: np.ndarray
    pair_face: np.ndarray


def rim_guard_precompute(template, depth_mm: float = GUARD_DEPTH_MM) -> RimGuardPre | None:
    """The pairs of ``template`` (None without regions, an anatomical frame or a rim).

    A guarded vertex is an endocardial vertex less than ``depth_mm`` below the rim (not on it); it is
    paired with every rim face whose centroid lies within one angular step of the endocardial circle
    (``2 pi / n``, ``n`` its vertices) of its own angle about the long axis.
    """
    if template.face_regions is None or template.vertex_regions is None or template.anatomy is None:
        return None
    F, fr, vr = template.F, template.face_regions, template.vertex_regions
    rim_faces = np.flatnonzero(fr == REGION_BASE)
    if rim_faces.size == 0:
        return None
    c, ex, ey, ez = template_axes(template)
    X = template.V - c
    z, angle = X @ ez, np.arctan2(X @ ey, X @ ex)
    rim_v = np.unique(F[rim_faces])
    circle = np.intersect1d(rim_v, np.flatnonzero(vr == REGION_ENDO))
    top = float(np.mean(z[rim_v]))
    guarded = np.flatnonzero((vr == REGION_ENDO) & (z < top) & (z > top - depth_mm))
    guarded = np.setdiff1d(guarded, rim_v)
    if guarded.size == 0 or circle.size < 3:
        return None
    Xf = X[F[rim_faces]].mean(axis=1)
    face_angle = np.arctan2(Xf @ ey, Xf @ ex)
    window = 2.0 * np.pi / circle.size
    diff = np.abs(np.angle(np.exp(1j * (angle[guarded][:, None] - face_angle[None, :]))))
    p, q = np.nonzero(diff < window)
    faces = rim_faces[q].astype(np.int64)
    used, pair_face = np.unique(faces, return_inverse=True)
    return RimGuardPre(vertices=guarded[p].astype(np.int64), faces=faces, rim_faces=used, pair_face=pair_face)


def rim_guard_penalty(V, F, pre: RimGuardPre, margin_mm: float = GUARD_MARGIN_MM, weight: float = 1.0):
    """``weight * sum_p hinge(d_p + margin)^2``, ``d_p = (v_p - c_p) . n_p``, and its gradient ``(n, 3)``.

    ``v_p`` a guarded endocardial vertex, ``c_p`` and ``n_p`` the centroid and unit outward normal of its
    rim face: ``d_p < 0`` while the vertex is on the wall's side of the face's plane.

    Notes
    -----
    ``dd/dv = n``, ``dd/dc = -n``, ``dd/dn = v - c``; the cotangents of ``c`` and ``n`` are summed per
    face and pulled back by :func:`~meshrecon.geometry.faces.face_centroids_vjp` and
    :func:`~meshrecon.geometry.faces.face_normals_vjp`.
    """
    V = np.asarray(V, float)
    inverse = pre.pair_face
    Fr = F[pre.rim_faces]
    C, N = face_centroids(V, Fr), face_normals(V, Fr)
    R = V[pre.vertices] - C[inverse]
    n = N[inverse]
    h = np.maximum(np.sum(R * n, axis=1) + float(margin_mm), 0.0)
    value = float(weight * np.sum(h * h))
    G = np.zeros_like(V)
    if value == 0.0:
        return value, G
    a = 2.0 * weight * h  # d value / d d_p
    np.add.at(G, pre.vertices, a[:, None] * n)
    gC = np.zeros_like(C)
    gN = np.zeros_like(N)
    np.add.at(gC, inverse, -a[:, None] * n)
    np.add.at(gN, inverse, a[:, None] * R)
    return value, G + face_centroids_vjp(V, Fr, gC) + face_normals_vjp(V, Fr, gN)


@dataclass(frozen=True)
class RimGuardTerm:
    """:func:`rim_guard_penalty` of the stage's mesh."""

    F: np.ndarray
    pre: RimGuardPre
    weight: float
    reads = ("V",)

    def __call__(self, state):
        v, g = rim_guard_penalty(state["V"], self.F, self.pre, weight=self.weight)
        return v, {"V": g}


def rim_guard_terms(ctx):
    """The rim's guard (``options.rim_guard_weight`` > 0), in every stage with free modes, where the template
    has a rim."""
    w = ctx.options.rim_guard_weight
    if ctx.has_modes and w > 0 and ctx.pre.rim_guard is not None:
        return [RimGuardTerm(ctx.pre.F, ctx.pre.rim_guard, w)], []
    return [], []
