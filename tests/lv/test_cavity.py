"""The LV cavity as a closed surface: watertight and outward on the template and on a deformed fit, its
volume the phantom's, its vertex map's adjoint checked, and templates without regions refused."""

import numpy as np
import pytest

import _meshes
from meshrecon.geometry import enclosed_volume
from meshrecon.geometry.topology import mesh_report
from meshrecon.lv.cavity import cavity_mesh, cavity_precompute, closed_region_precompute
from meshrecon.lv.regions import REGION_EPI
from meshrecon.lv.template import Template
from meshrecon.testing import check_vjp


def test_the_cavity_is_closed_outward_and_as_large_as_the_shape_says(template_2000):
    Vc, Fc = cavity_mesh(template_2000)
    r = mesh_report(Vc, Fc)
    assert r.watertight and r.genus == 0 and r.signed_volume > 0
    assert enclosed_volume(Vc, Fc) / 1000.0 == pytest.approx(template_2000.shape.cavity_volume_ml, rel=0.02)
    pre = cavity_precompute(template_2000)
    np.testing.assert_array_equal(cavity_mesh(template_2000, pre=pre)[1], Fc)
    assert pre.faces.shape[0] == Fc.shape[0] and pre.loop.size >= 3


def test_a_deformed_fit_keeps_a_closed_cavity(template_small):
    V = _meshes.deformed_template(template_small, amplitude=2.0)[0]
    Vc, Fc = cavity_mesh(template_small, V)
    assert mesh_report(Vc, Fc).watertight and enclosed_volume(Vc, Fc) > 0
    np.testing.assert_allclose(Vc[-1], Vc[:-1][cavity_precompute(template_small).loop].mean(axis=0))  # the cap centre


def test_the_vertex_map_and_its_adjoint(template_small, rng):
    pre = cavity_precompute(template_small)
    n = template_small.n_vertices
    check_vjp(pre.vertices, lambda V, G: pre.vertices_vjp(G, n), template_small.V + rng.normal(0, 0.5, (n, 3)),
              name="cavity vertices", full=False).raise_if_failed()


def test_the_epicardium_closes_too_and_a_template_without_regions_is_refused(template_small):
    epi = closed_region_precompute(template_small, REGION_EPI)
    Ve = epi.vertices(template_small.V)
    assert mesh_report(Ve, epi.faces).watertight and enclosed_volume(Ve, epi.faces) > 0
    bare = Template(V=template_small.V, F=template_small.F, name="bare")
    with pytest.raises(ValueError, match="template 'bare': has no face regions; closing the endocardium needs them"):
        cavity_precompute(bare)
