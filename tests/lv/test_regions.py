"""The LV template's regions: three distinct values, named; every face in one, every vertex on a wall."""

import numpy as np

from meshrecon.lv.regions import REGION_BASE, REGION_ENDO, REGION_EPI, REGION_NAMES


def test_three_named_regions_cover_the_template(template_small):
    assert len({REGION_ENDO, REGION_EPI, REGION_BASE}) == 3
    assert REGION_NAMES == {REGION_ENDO: "endocardium", REGION_EPI: "epicardium", REGION_BASE: "base"}
    assert set(np.unique(template_small.face_regions)) == set(REGION_NAMES)
    # the rim's vertices are its two circles', endocardial and epicardial: no vertex is the base's alone
    assert set(np.unique(template_small.vertex_regions)) == {REGION_ENDO, REGION_EPI}
    assert template_small.face_regions.shape == (template_small.n_faces,)
