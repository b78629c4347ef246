"""The closed surfaces of a biventricular fit, as biv-me exports them, and their measures.

* ``lv_endo``: the LV cavity (endocardium and the cap over its basal ring);
* ``rv_endo``: the RV cavity (the fitted closed RV endocardium);
* ``epi``: the epicardium over both ventricles, remeshed isotropically (gpytoolbox): the union
  (manifold3d, exact mesh Booleans) of the LV's outer surface and the RV's, which is the RV
  endocardium with its free wall moved out by the wall's thickness (:func:`rv_epicardium`).

The myocardium of both ventricles is inside ``epi`` and outside both cavities.
"""

from __future__ import annotations

import numpy as np

from ..dvs.closest import closest_points
from ..geometry.remesh import isotropic_remesh
from ..geometry.topology import mesh_report
from ..geometry.vertices import vertex_normals
from ..lv.template import REGION_EPI
from ..lv.cavity import cavity_mesh, closed_region_precompute
from .template import REGION_RV_BASE, REGION_RV_EPI, REGION_RV_FREE, REGION_RV_SEPTUM
from .wall import tapered

__all__ = ["SEPTAL_BRIDGE_MM", "MYOCARDIUM_DENSITY_G_ML", "lv_outer_surface", "rv_epicardium", "epicardium",
           "epicardium_regions", "biv_surfaces", "septal_thickness"]

#: Myocardial density (g/ml), the value of the UK Biobank and biv-me pipelines.
MYOCARDIUM_DENSITY_G_ML = 1.05
#: How far (mm) the RV's septal surface is moved into the LV for the epicardium's union.
SEPTAL_BRIDGE_MM = 10.0


def rv_epicardium(V, F, vertex_regions, thickness_mm) -> np.ndarray:
    """The RV's outer surface: the RV endocardium's free wall moved out along its normals.

    The offset is ``thickness_mm`` (a number, or one per vertex: a fitted thickness field) on the
    free wall and zero on the basal plane (the valves), tapered over a few rings between them. The
    septum, which is the LV's wall, is moved
    :data:`SEPTAL_BRIDGE_MM` into the LV, so that the union with the LV's outer surface is one
    closed surface even where the fit leaves a gap between the two.

    Returns
    -------
    (n, 3) float ndarray
        Vertices with the RV template's connectivity ``F``.
    """
    reg = np.asarray(vertex_regions)
    t = np.broadcast_to(np.asarray(thickness_mm, float), reg.shape)
    target = np.where(reg == REGION_RV_FREE, t, np.where(reg == REGION_RV_SEPTUM, SEPTAL_BRIDGE_MM, 0.0))
    return V + tapered(F, target, reg == REGION_RV_BASE)[:, None] * vertex_normals(V, F)


def lv_outer_surface(template, V):
    """The LV's closed outer surface, world mm: its epicardium and the cap over the epicardium's basal ring
    (``V``: the fitted vertices of the LV ``template``). Returns ``V, F``."""
    pre = closed_region_precompute(template, REGION_EPI)
    return pre.vertices(V), pre.faces


def _manifold(V, F):
    import manifold3d

    return manifold3d.Manifold(manifold3d.Mesh(vert_properties=np.ascontiguousarray(V, np.float32),
                                               tri_verts=np.ascontiguousarray(F, np.uint32)))


def _mean_edge(V, F) -> float:
    E = np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    return float(np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1).mean())


def epicardium(lv_outer, rv_outer):
    """The epicardium over both ventricles: the union of two closed outer surfaces ``(V, F)``.

    Raises
    ------
    RuntimeError
        If the Boolean fails or gives no closed genus-0 surface (manifold3d reports rather
        than raises; an empty result is caught here).
    """
    a, b = _manifold(*lv_outer), _manifold(*rv_outer)
    for name, m in (("the LV's outer surface", a), ("the RV's outer surface", b)):
        if m.is_empty():
            raise RuntimeError(f"epicardium: {name} is not a closed manifold surface ({m.status()})")
    u = a + b
    mesh = u.to_mesh()
    V, F = np.asarray(mesh.vert_properties, np.float64)[:, :3], np.asarray(mesh.tri_verts, np.int32)
    if not u.is_empty() and F.shape[0]:
        # the Boolean's seams leave slivers: remesh isotropically at the two surfaces' mean edge length
        edge = np.mean([_mean_edge(*lv_outer), _mean_edge(*rv_outer)])
        V, F = isotropic_remesh(V, F, float(edge), 10, name="epicardium")
    V, F = np.asarray(V, np.float64), np.asarray(F, np.int64)
    rep = mesh_report(V, F)
    if u.is_empty() or not rep.watertight or rep.n_components != 1:
        raise RuntimeError(f"epicardium: the union of the LV and RV outer surfaces is not one closed surface "
                           f"({rep.n_components} components, {rep.n_boundary_edges} boundary edges)")
    return V, F


def septal_thickness(lv_cavity, V_rv, vertex_regions) -> np.ndarray:
    """Distances (mm) from the RV's septal vertices to the LV cavity surface: the septum's thickness."""
    Vc, Fc = lv_cavity
    sept = np.asarray(vertex_regions) == REGION_RV_SEPTUM
    return closest_points(np.ascontiguousarray(V_rv[sept]), Vc, Fc).distance


def biv_surfaces(result) -> dict:
    """The closed surfaces ``(V, F)`` of a :class:`BivResult`: ``lv_endo``, ``rv_endo``, ``epi`` (with ``epi_regions``
    per vertex), and the LV's and the RV's outer surfaces ``lv_outer``, ``rv_outer``."""
    lv, rv, t = result.lv, result.rv, result.template
    lv_outer = lv_outer_surface(t.lv, lv.V)
    rv_outer = (rv_epicardium(rv.V, rv.F, t.rv.vertex_regions, result.rv_thickness()), rv.F)
    epi = epicardium(lv_outer, rv_outer)
    return {"lv_endo": cavity_mesh(t.lv, lv.V), "rv_endo": (rv.V, rv.F), "rv_outer": rv_outer,
            "lv_outer": lv_outer, "epi": epi, "epi_regions": epicardium_regions(epi[0], lv_outer, rv_outer)}


def epicardium_regions(P, lv_outer, rv_outer) -> np.ndarray:
    """Per epicardial vertex: LV epicardium (:data:`~meshrecon.lv.template.REGION_EPI`) or RV epicardium
    (:data:`~meshrecon.biv.template.REGION_RV_EPI`), whichever outer surface is nearer."""
    d_lv = closest_points(np.ascontiguousarray(P), *lv_outer).distance
    d_rv = closest_points(np.ascontiguousarray(P), *rv_outer).distance
    return np.where(d_rv < d_lv, REGION_RV_EPI, REGION_EPI).astype(np.int64)
