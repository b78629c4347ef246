"""The biventricular template: the RV cavity beside the LV, closed, genus 0, good triangles, regions."""

import numpy as np
import pytest

from meshrecon.biv.template import (REGION_RV_BASE, REGION_RV_FREE, REGION_RV_SEPTUM, RVShape, biv_template,
                                    rv_template, rv_template_from_recipe)
from meshrecon.geometry.topology import mesh_report
from meshrecon.lv.template import LVShape


@pytest.mark.parametrize("n", [1000, 4000])
def test_rv_template_is_a_closed_genus0_surface_of_good_triangles(n):
    t = rv_template(n)
    r = mesh_report(t.V, t.F)
    assert r.watertight and r.genus == 0 and r.n_components == 1
    assert abs(t.n_faces - n) <= 0.04 * n
    assert t.good_angle_ratio() >= 0.95
    assert r.signed_volume > 0  # outward


def test_rv_template_volume_is_the_implicit_solids():
    """The contoured, remeshed cavity holds the ellipsoid part outside the LV and under the base (0.5 mm grid)."""
    shape, lv = RVShape(), LVShape()
    h = 0.5
    c, a = np.array([shape.centre_x, 0.0, shape.centre_z]), np.array([shape.radius_x, shape.radius_y, shape.length])
    axes = [np.arange(c[i] - a[i] + h / 2, c[i] + a[i], h) for i in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    inside = (((X - c[0]) / a[0]) ** 2 + (Y / a[1]) ** 2 + ((Z - c[2]) / a[2]) ** 2 < 1) & (Z < 0)
    g = shape.septal_gap
    inside &= (X / (lv.epi_radius + g)) ** 2 + (Y / (lv.epi_radius + g)) ** 2 + ((Z + lv.base_height) / (lv.epi_length + g)) ** 2 > 1
    truth = inside.sum() * h**3
    t = rv_template(4000)
    # the 1.5 mm smoothing before contouring rounds the crescent's edges and tips: 3.5 % less
    assert mesh_report(t.V, t.F).signed_volume == pytest.approx(0.965 * truth, rel=0.01)


def test_rv_regions_septum_on_the_lv_base_on_the_plane():
    t, lv = rv_template(2000), LVShape()
    reg = t.vertex_regions
    assert set(np.unique(reg)) == {REGION_RV_SEPTUM, REGION_RV_FREE, REGION_RV_BASE}
    V = t.V
    q = np.sqrt((V[:, 0] / lv.epi_radius) ** 2 + (V[:, 1] / lv.epi_radius) ** 2 + ((V[:, 2] + lv.base_height) / lv.epi_length) ** 2)
    assert np.all(q[reg == REGION_RV_SEPTUM] < q[reg == REGION_RV_FREE].min() + 0.2)
    assert np.median(q[reg == REGION_RV_SEPTUM]) < np.median(q[reg == REGION_RV_FREE])
    assert np.all(V[reg == REGION_RV_BASE, 2] > -3.0)
    assert t.face_regions.shape == (t.n_faces,)


@pytest.mark.parametrize("faces", [1500, 6000])
def test_biv_template_between_3000_and_12000_faces(faces):
    b = biv_template(faces, faces)
    assert 3000 <= b.n_faces <= 12200
    assert b.good_angle_ratio() >= 0.95
    V, F, reg = b.mesh()
    assert V.shape[0] == b.lv.n_vertices + b.rv.n_vertices and reg.shape == (V.shape[0],)
    assert mesh_report(V, F).closed and mesh_report(V, F).n_components == 2
    # the insertion points: on the septum's edge with the free wall, anterior (+y) and inferior (-y)
    ins = b.rv.V[b.insertions]
    assert ins[0, 1] > 0 > ins[1, 1]
    assert np.all(b.rv.vertex_regions[b.insertions] == REGION_RV_SEPTUM)


def test_rv_recipe_rebuilds_the_template():
    t = rv_template(1000, RVShape(radius_y=36.0))
    u = rv_template_from_recipe(t.recipe)
    np.testing.assert_array_equal(t.F, u.F)
    np.testing.assert_allclose(t.V, u.V)
    with pytest.raises(ValueError, match="unknown template generator"):
        rv_template_from_recipe({"generator": "lv_template"})


def test_bad_rv_template_arguments_are_named():
    with pytest.raises(ValueError, match="n_faces"):
        rv_template(100)
    with pytest.raises(ValueError, match="rv_shape.radius_x"):
        RVShape(radius_x=-1.0)
    with pytest.raises(ValueError, match="inside the LV epicardium"):
        rv_template(1000, RVShape(centre_x=0.0, radius_x=5.0, radius_y=5.0, length=10.0, centre_z=-20.0))
