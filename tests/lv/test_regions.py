"""The LV template's regions: three distinct values, named; every face and every vertex in one."""

import numpy as np
import pytest

from meshrecon.lv.regions import REGION_BASE, REGION_ENDO, REGION_EPI, REGION_NAMES
from meshrecon.lv.template import lv_template


@pytest.mark.parametrize("faces", [1000, 2000, 4000])
def test_three_named_regions_cover_the_template(faces):
    t = lv_template(faces)
    assert len({REGION_ENDO, REGION_EPI, REGION_BASE}) == 3
    assert REGION_NAMES == {REGION_ENDO: "endocardium", REGION_EPI: "epicardium", REGION_BASE: "base"}
    assert set(np.unique(t.face_regions)) == set(REGION_NAMES)
    # the rim's two circles are the walls' vertices; a fine template's rim has vertices of its own between them
    assert {REGION_ENDO, REGION_EPI} <= set(np.unique(t.vertex_regions)) <= set(REGION_NAMES)
    assert t.face_regions.shape == (t.n_faces,)
