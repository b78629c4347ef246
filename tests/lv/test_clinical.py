import numpy as np
import pytest

from meshrecon.lv.clinical import clinical_measures, face_regions_from_vertices, strains, volumes
from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.lv.phantoms import cycle_strains, end_systole

from _phantoms import lv_inputs


def test_face_regions_are_recovered_from_vertex_regions(template_2000):
    t = template_2000
    np.testing.assert_array_equal(face_regions_from_vertices(t.F, t.vertex_regions), t.face_regions)


def test_volumes_of_the_template(template_2000):
    t = template_2000
    v = volumes(t.V, t.F, t.vertex_regions)
    assert v["cavity_ml"] == pytest.approx(t.shape.cavity_volume_ml, rel=0.02)
    assert v["myocardium_ml"] == pytest.approx(t.shape.myocardial_volume_ml, rel=0.01)
    assert v["myocardial_mass_g"] == pytest.approx(1.05 * v["myocardium_ml"])


def test_strains_of_a_known_deformation(template_2000):
    t = template_2000
    Ves = t.V * np.array([0.8, 0.8, 0.85])  # radial -20 %, axial -15 %
    s = strains(t.V, Ves, t.F, t.vertex_regions, t.frames, t.V)
    assert s["gcs_endo_pct"] == pytest.approx(-20.0, abs=0.1)  # circumference scales with the radius
    assert -20.0 < s["gls_endo_pct"] < -15.0  # meridians mix radial and axial shortening
    none = strains(t.V, t.V + 3.0, t.F, t.vertex_regions, t.frames, t.V)  # a translation: no strain
    assert abs(none["gls_pct"]) < 1e-9 and abs(none["gcs_pct"]) < 1e-9


@pytest.mark.slow
@pytest.mark.parametrize("case", ["sax+lax", "dense"])
def test_ef_volumes_and_strains_on_phantoms(case, ed, phantom_fit):
    es = end_systole(ed)
    name = "dense" if case == "dense" else "sax5+lax"
    a, b = phantom_fit(name)[0], fit_labels(lv_inputs(es, name), FitOptions(myo=2, cavity=1, rv=3))
    t = a.template
    m = clinical_measures(a.V, b.V, t.F, t.vertex_regions, t.frames, t.V)
    true_ef = 100 * (1 - es.cavity_volume_ml / ed.cavity_volume_ml)
    # measured (sax+lax / dense): EF -0.80 / -0.52 points, EDV -1.7 / -0.8 %, ESV +0.0 / +0.3 %
    assert m["ef_pct"] == pytest.approx(true_ef, abs=1.2)
    assert m["edv_ml"] == pytest.approx(ed.cavity_volume_ml, rel=0.022)
    assert m["esv_ml"] == pytest.approx(es.cavity_volume_ml, rel=0.008)
    # against the phantom's analytic strains (meridian arcs and the mid-level perimeter of the
    # spheroids, not the mesh operator): measured GLS +0.12 / +0.33, GCS +2.19 / +1.69 (the mesh's
    # mid-level ring sits where the wall is less curved), mid-wall GLS +0.16 / -0.56, GCS +0.74 / +0.06
    exact = {k: v[1] for k, v in cycle_strains([ed, es]).items()}
    assert exact["gcs_endo"] == pytest.approx(-28.0)  # the endocardium contracts radially to 72 %
    for key, ref, tol in (("gls_pct", "gls_endo", 0.7), ("gcs_pct", "gcs_endo", 2.6),
                          ("gls_midwall_pct", "gls_mid", 0.9), ("gcs_midwall_pct", "gcs_mid", 1.0)):
        assert m[key] == pytest.approx(exact[ref], abs=tol), (key, m[key], exact[ref])
    assert m["gcs_midwall_pct"] > m["gcs_endo_pct"]  # the endocardium shortens most


def test_inside_out_mesh_is_refused(template_2000):
    t = template_2000
    with pytest.raises(ValueError, match="inside out"):
        clinical_measures(t.V, t.V, t.F[:, ::-1], t.vertex_regions)
