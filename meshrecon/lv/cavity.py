"""The LV cavity as a closed surface: the endocardium and a cap over its basal ring, as a map of the
template's vertices (what the cavity's volume, its data term and its bounds read).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .regions import REGION_ENDO, REGION_NAMES

if TYPE_CHECKING:
    from .template import Template

__all__ = ["CavityPre", "cavity_precompute", "closed_region_precompute", "cavity_mesh"]


@dataclass(frozen=True)
class CavityPre:
    """What the closed cavity of a template is made of (built once by :func:`cavity_precompute`).

    Attributes
    ----------
    endo : (k,) int ndarray
        Template vertex indices of the endocardium; the cavity mesh's vertices ``0..k-1``.
    loop : (b,) int ndarray
        The endocardial basal ring, as indices into ``endo``.
    faces : (mc, 3) int ndarray
        Outward-oriented cavity faces on ``endo`` plus the cap centre (index ``k``).
    """

    endo: np.ndarray
    loop: np.ndarray
    faces: np.ndarray

    def vertices(self, V) -> np.ndarray:
        """``(k + 1, 3)`` cavity vertices of a mesh with the template's connectivity."""
        E = V[self.endo]
        return np.vstack([E, E[self.loop].mean(axis=0)])

    def vertices_vjp(self, G, n: int) -> np.ndarray:
        """``(n, 3)`` cotangent on the mesh vertices of a cotangent ``G`` on :meth:`vertices`."""
        out = np.zeros((n, 3))
        out[self.endo] += G[:-1]
        out[self.endo[self.loop]] += G[-1] / self.loop.size  # the cap centre is the mean of the ring
        return out


def cavity_precompute(template: Template) -> CavityPre:
    """The endocardial map, basal ring and cap of a template's cavity (validated once)."""
    return closed_region_precompute(template, REGION_ENDO, flip=True)


def closed_region_precompute(template: Template, region: int, flip: bool = False) -> CavityPre:
    """One region of a template (e.g. the epicardium) closed by a fan over its basal ring.

    ``flip``: reverse the region's faces (the endocardium faces the myocardium; its cavity
    faces out of the blood pool). The fan is oriented consistently with the region's faces.
    """
    import igl

    what = REGION_NAMES.get(region, f"region {region}")
    if template.face_regions is None:
        raise ValueError(f"template {template.name!r}: has no face regions; closing the {what} needs them")
    part = template.F[template.face_regions == region]
    used = np.unique(part)
    remap = np.full(template.n_vertices, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    Fe = remap[part][:, ::-1] if flip else remap[part]
    loop = np.asarray(igl.boundary_loop(np.ascontiguousarray(Fe)), dtype=np.int64) if part.size else np.zeros(0, int)
    if loop.size < 3:
        raise ValueError(f"template {template.name!r}: the {what} has no basal boundary loop")
    c = used.size
    fan = np.stack([loop, np.roll(loop, -1), np.full(loop.size, c)], axis=1)
    # orient the fan consistently with the region's faces: a boundary edge (a, b) of Fe must
    # appear as (b, a) in the cap
    edges = {(int(x), int(y)) for f in Fe for x, y in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0]))}
    if (int(fan[0, 0]), int(fan[0, 1])) in edges:
        fan = fan[:, [1, 0, 2]]
    return CavityPre(endo=used, loop=loop, faces=np.vstack([Fe, fan]))


def cavity_mesh(template: Template, V=None, pre: CavityPre | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The closed LV cavity: endocardial faces, flipped to face out of the cavity, closed
    by a fan from the centroid of the endocardial basal ring (the mitral/aortic plane).

    Parameters
    ----------
    template : Template
        Must carry face regions (the procedural LV does).
    V : (n, 3) float ndarray, optional
        Deformed vertex positions with the template's connectivity (default: the template).
    pre : CavityPre, optional
        :func:`cavity_precompute` of the template, built here if not given.

    Returns
    -------
    Vc : (k + 1, 3) ndarray
        The endocardial vertices, then the cap centre.
    Fc : (mc, 3) int ndarray
        Outward-oriented faces; ``enclosed_volume(Vc, Fc)`` is the cavity volume.
    """
    pre = cavity_precompute(template) if pre is None else pre
    V = template.V if V is None else np.asarray(V, dtype=np.float64)
    if V.shape != template.V.shape:
        raise ValueError(f"V: expected shape {template.V.shape}, got {V.shape}")
    return pre.vertices(V), pre.faces
