"""The closed surfaces of a biventricular fit: the epicardium's union, the RV's outer surface, the septum."""

import numpy as np
import pytest

import _meshes
from meshrecon.biv.surfaces import SEPTAL_BRIDGE_MM, biv_surfaces, epicardium, rv_epicardium, septal_thickness
from meshrecon.biv.template import REGION_RV_BASE, REGION_RV_FREE, REGION_RV_SEPTUM, rv_template
from meshrecon.geometry import enclosed_volume
from meshrecon.geometry.topology import mesh_report
from meshrecon.geometry.vertices import vertex_normals


def test_epicardium_is_the_union_of_two_overlapping_spheres():
    r, d = 20.0, 24.0
    A = _meshes.icosphere(4, r)
    B = (A[0] + [d, 0.0, 0.0], A[1])
    V, F = epicardium(A, B)
    rep = mesh_report(V, F)
    assert rep.watertight and rep.genus == 0 and rep.n_components == 1
    lens = np.pi * (4 * r + d) * (2 * r - d) ** 2 / 12.0
    union = 2 * enclosed_volume(*A) - lens * (enclosed_volume(*A) / (4 / 3 * np.pi * r**3))
    assert enclosed_volume(V, F) == pytest.approx(union, rel=0.01)


def test_epicardium_of_two_apart_surfaces_is_an_error():
    A = _meshes.icosphere(2, 5.0)
    with pytest.raises(RuntimeError, match="not one closed surface"):
        epicardium(A, (A[0] + [30.0, 0, 0], A[1]))


def test_rv_outer_surface_moves_the_free_wall_out_by_the_thickness():
    t = rv_template(1000)
    W = rv_epicardium(t.V, t.F, t.vertex_regions, 3.5)
    off = np.einsum("ij,ij->i", W - t.V, vertex_normals(t.V, t.F))
    reg = t.vertex_regions
    assert np.all(off[reg == REGION_RV_BASE] == 0.0)
    free_inner = (reg == REGION_RV_FREE) & np.isclose(off, 3.5, atol=0.05)
    assert free_inner.sum() > 0.5 * (reg == REGION_RV_FREE).sum()  # the free wall away from its edges: 3.5 mm
    assert np.median(off[reg == REGION_RV_SEPTUM]) == pytest.approx(SEPTAL_BRIDGE_MM, abs=0.5)
    assert mesh_report(W, t.F).closed


def test_septal_thickness_is_the_distance_to_the_lv_cavity():
    t = rv_template(1000)
    cav = _meshes.icosphere(3, 10.0)
    sept = t.vertex_regions == REGION_RV_SEPTUM
    d = septal_thickness(cav, t.V, t.vertex_regions)
    assert d.shape == (int(sept.sum()),)
    np.testing.assert_allclose(d, np.linalg.norm(t.V[sept], axis=1) - 10.0, atol=0.2)


@pytest.mark.slow
def test_surfaces_of_the_phantom_fit_are_closed_and_nested(biv_fit_ed):
    r, _ = biv_fit_ed
    s = biv_surfaces(r)
    for k in ("lv_endo", "rv_endo", "epi"):
        rep = mesh_report(*s[k])
        assert rep.watertight and rep.genus == 0, k
    vol = {k: enclosed_volume(*s[k]) for k in ("lv_endo", "rv_endo", "epi", "lv_outer", "rv_outer")}
    # the epicardium holds both cavities and the LV wall; the RV's free wall adds to the LV's outside
    assert vol["epi"] > vol["lv_outer"] + vol["rv_endo"]
    assert vol["lv_outer"] > vol["lv_endo"]
