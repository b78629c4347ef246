"""A cohort subject fitted with both ventricles: the summary row's RV columns."""

import json
import os

import pytest

from meshrecon.batch import SUMMARY_COLUMNS
from meshrecon.batch.subject import process_subject
from meshrecon.biv.phantom import biv_end_systole, biv_phantom
from meshrecon.io.volumes import write_labels
from meshrecon.lv.phantoms import lax_slice, sax_stack

FOV = 170.0


@pytest.mark.slow
def test_a_biventricular_subject_has_its_rv_columns(tmp_path):
    ed = biv_phantom()
    es = biv_end_systole(ed)
    row = {"subject": "S1", "preset": "", "myo": 2, "cavity": 1, "rv": 3, "sax_4d": "",
           "options": json.dumps({"template": "biv"})}
    for name, ph in (("ed", ed), ("es", es)):
        sax, lax = tmp_path / f"{name}_sax.nii.gz", tmp_path / f"{name}_4ch.nii.gz"
        for p, v in ((sax, sax_stack(ph, n_slices=10, slice_spacing=10.0, fov=FOV)), (lax, lax_slice(ph, "4ch", fov=FOV))):
            write_labels(p, v.labels, v.affine)
        row[f"{name}_sax"], row[f"{name}_lax"] = str(sax), str(lax)
    out = tmp_path / "out"
    out.mkdir()
    summary = process_subject(row, str(out))
    assert summary["status"] == "ok", summary["reason"]
    assert {"rvedv_ml", "rvesv_ml", "rvef_pct"} <= set(SUMMARY_COLUMNS)
    truth_ef = 100 * (1 - es.rv_volume_ml() / ed.rv_volume_ml())
    assert summary["rvedv_ml"] == pytest.approx(ed.rv_volume_ml(), rel=0.03)
    assert abs(summary["rvef_pct"] - truth_ef) < 3.0
    for phase in ("ed", "es"):
        assert {"rv_endo.ply", "epi.ply", "report.html"} <= set(os.listdir(out / "S1" / phase))
    with open(out / "S1" / "clinical.json") as fh:
        assert json.load(fh)["rvef_pct"] == pytest.approx(summary["rvef_pct"], abs=1e-3)
