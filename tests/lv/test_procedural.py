"""The procedural mesh of the canonical LV: watertight, genus 0, good triangles at every size."""

import pytest

from meshrecon import geometry as G
from meshrecon.lv.template import lv_template
from meshrecon.geometry.topology import mesh_report


@pytest.mark.parametrize("n", [800, 2000, 4000, 8000])
def test_template_is_watertight_genus0_good_quality(n):
    t = lv_template(n)
    r = mesh_report(t.V, t.F)
    assert r.watertight and r.genus == 0 and r.n_components == 1
    assert t.good_angle_ratio() >= 0.95
    assert abs(t.n_faces - n) <= 0.03 * n
    assert r.signed_volume > 0


def test_face_count_extremes():
    for n in (500, 10000):
        t = lv_template(n)
        assert t.good_angle_ratio() >= 0.95 and abs(t.n_faces - n) <= 0.03 * n


def test_volume_converges_to_analytic_wall_volume():
    t = lv_template(8000)
    vol = G.enclosed_volume(t.V, t.F) / 1000.0
    assert vol == pytest.approx(t.shape.myocardial_volume_ml, rel=2e-3)
    assert 100 < t.shape.myocardial_volume_ml < 130 and 120 < t.shape.cavity_volume_ml < 160
