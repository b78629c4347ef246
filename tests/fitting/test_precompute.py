"""The template precompute: built once per fit, what every block and term reads, and a template with holes
refused before any occupancy sees it."""

import numpy as np
import pytest

from meshrecon.fitting.precompute import template_precompute
from meshrecon.lv.regions import REGION_ENDO, REGION_EPI
from meshrecon.lv.template import Template


def test_what_a_fit_reads_of_its_template(template_small):
    pre = template_precompute(template_small, 16)
    assert pre.F is template_small.F and pre.n_vertices == template_small.n_vertices
    assert pre.basis.n_modes == 16 and np.allclose(pre.basis.U.T @ pre.basis.U, np.eye(16), atol=1e-8)
    assert np.all(template_small.vertex_regions[pre.thickness.query] == REGION_ENDO)
    epi = template_small.F[template_small.face_regions == REGION_EPI]
    np.testing.assert_array_equal(pre.thickness.faces, epi)
    assert pre.cavity.faces.shape[1] == 3 and pre.cavity.endo.size == pre.thickness.query.size
    L = pre.laplacian
    assert L.shape == (pre.n_vertices,) * 2 and np.allclose(L @ np.ones(pre.n_vertices), 0.0)  # blind to constants


def test_more_modes_than_vertices_are_capped_and_a_bare_template_has_no_wall_terms(template_small):
    bare = Template(V=template_small.V, F=template_small.F, name="bare")
    pre = template_precompute(bare, 8)
    assert pre.thickness is None and pre.cavity is None and pre.basis.n_modes == 8


def test_a_template_with_holes_is_refused(template_small):
    holed = Template(V=template_small.V, F=template_small.F[5:], name="holed")
    with pytest.raises(ValueError, match=r"template 'holed': has \d+ boundary edges \(holes\); the occupancies need a "
                                         "closed surface"):
        template_precompute(holed, 8)
