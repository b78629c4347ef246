"""A fit's report and folder, from Python: what the report holds, the files written all or nothing, and an
existing folder kept unless forced."""

import json

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.options import Stage
from meshrecon.io.meshes import read_mesh
from meshrecon.lv.phantoms import lax_slice, sax_stack
from meshrecon.outputs import fit_report, write_fit_outputs

FAST = (Stage("pose", 0, 4.0, 2000, 15), Stage("ghd-9", 9, 2.0, 3000, 15))


@pytest.fixture(scope="module")
def fit(ed):
    vols = [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch")]
    return fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, stages=FAST)), vols


def test_the_report_says_how_far_to_trust_the_fit(fit):
    r, _ = fit
    rep = fit_report(r)
    assert {"dice", "gar", "mesh", "volumes", "stages", "evaluations", "warnings", "options", "versions", "base",
            "capacity", "frame", "samples"} <= set(rep)
    assert rep["mesh"]["watertight"] and rep["mesh"]["genus"] == 0 and rep["mesh"]["self_intersections"] == 0
    assert [st["name"] for st in rep["stages"]] == ["pose", "ghd-9"]
    assert rep["evaluations"] == sum(st["n_evals"] for st in r.stages)
    assert rep["volumes"]["cavity_ml"] > 0 and rep["volumes"]["myocardium_ml"] > 0
    assert rep["units"] == "mm, world (scanner) coordinates" and rep["options"]["stages"][0]["name"] == "pose"


def test_the_folder_holds_every_file_and_an_existing_one_needs_force(fit, tmp_path):
    r, vols = fit
    out = tmp_path / "fit"
    rep = write_fit_outputs(r, vols, str(out), overlay=False, page=None)
    assert sorted(p.name for p in out.iterdir()) == ["mesh.ply", "params.npz", "report.json"]
    assert json.loads((out / "report.json").read_text())["dice"]["overall"] == pytest.approx(rep["dice"]["overall"])
    m = read_mesh(out / "mesh.ply")
    np.testing.assert_allclose(m.V, r.V, atol=1e-5)
    np.testing.assert_array_equal(m.F, r.F)
    with np.load(out / "params.npz") as p:
        np.testing.assert_allclose(p["phi"], r.params.phi)
    with pytest.raises(FileExistsError):
        write_fit_outputs(r, vols, str(out), overlay=False, page=None)
    write_fit_outputs(r, vols, str(out), force=True)
    assert {"overlay.png", "report.html"} <= {p.name for p in out.iterdir()}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit"]  # no temporary folder left
