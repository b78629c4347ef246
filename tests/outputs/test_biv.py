"""What a biventricular fit writes, and how its folder reads back."""

import json
import os

import numpy as np
import pytest

from meshrecon.outputs.biv import BIV_FILES, write_biv_outputs
from meshrecon.biv.template import REGION_RV_SEPTUM
from meshrecon.geometry import enclosed_volume
from meshrecon.geometry.topology import mesh_report
from meshrecon.io.meshes import read_mesh
from meshrecon.outputs.folder import read_fit_folder


@pytest.fixture(scope="module")
def folder(biv_fit_ed, tmp_path_factory):
    r, vols = biv_fit_ed
    out = str(tmp_path_factory.mktemp("biv") / "fit")
    rep = write_biv_outputs(r, vols, out)
    return out, rep, r


@pytest.mark.slow
def test_the_folder_holds_every_surface_closed(folder):
    out, rep, r = folder
    assert set(os.listdir(out)) == set(BIV_FILES.values()) | {"report.json", "params.npz", "overlay.png",
                                                                   "report.html"}
    assert not [p for p in os.listdir(os.path.dirname(out)) if p.startswith(".")]  # no temporary left
    for k in ("lv_endo", "rv_endo", "epi"):
        m = read_mesh(os.path.join(out, BIV_FILES[k]))
        assert mesh_report(m.V, m.F).watertight, k
    epi = read_mesh(os.path.join(out, "epi.ply"))
    assert set(np.unique(epi.vertex_attributes["region"]).astype(int)) == {1, 6}  # LV and RV epicardium
    m = read_mesh(os.path.join(out, "rv_endo.ply"))
    assert rep["volumes"]["rv_cavity_ml"] == pytest.approx(enclosed_volume(m.V, m.F) / 1000.0, abs=1e-3)  # 3 decimals
    with open(os.path.join(out, "report.json")) as fh:
        written = json.load(fh)
    assert written["template"] == "biv" and written["lv"]["dice"]["overall"] > 0.9
    assert written["rv"]["mesh"]["watertight"] and written["rv"]["mesh"]["gar"] >= 0.95
    assert 5.0 < written["thickness_mm"]["septum_median"] < 15.0  # the phantom's septum: 8 mm
    assert set(written["rv"]["insertion_points_mm"]) == {"anterior", "inferior"}


@pytest.mark.slow
def test_the_folder_reads_back_as_two_surfaces(folder):
    out, _, r = folder
    f = read_fit_folder(out)
    assert f.is_biv
    V, F, reg = f.part("rv")
    np.testing.assert_allclose(V, r.rv.V, atol=1e-5)
    np.testing.assert_array_equal(F, r.rv.F)
    assert reg.min() == REGION_RV_SEPTUM
    Vl, Fl, _ = f.part("lv")
    np.testing.assert_array_equal(Fl, r.lv.F)
    t = f.rv_template()
    np.testing.assert_allclose(t.V, r.template.rv.V)
    assert f.template().n_faces == r.lv.template.n_faces
    with pytest.raises(ValueError, match="expected 'lv' or 'rv'"):
        f.part("la")
