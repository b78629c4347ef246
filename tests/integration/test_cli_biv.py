"""The biventricular command line: template, fit, clinical and cycle with --template biv."""

import json
import os

import numpy as np
import pytest

from meshrecon.biv.phantom import biv_cycle, biv_end_systole, biv_phantom
from meshrecon.cli import main
from meshrecon.io.cine import write_cine
from meshrecon.io.meshes import read_mesh
from meshrecon.io.volumes import write_labels
from meshrecon.lv.phantoms import cine_lax, cine_stack, lax_slice, sax_stack

from _cli import one_line_error, run

FOV = 170.0
LABELS = ["--myo", "2", "--cavity", "1", "--rv", "3", "--quiet"]


def _write(ph, folder):
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name, v in (("sax", sax_stack(ph, n_slices=10, slice_spacing=10.0, fov=FOV)), ("4ch", lax_slice(ph, "4ch", fov=FOV)),
                    ("2ch", lax_slice(ph, "2ch", fov=FOV))):
        paths.append(os.path.join(folder, f"{name}.nii.gz"))
        write_labels(paths[-1], v.labels, v.affine)
    return paths


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    root = tmp_path_factory.mktemp("bivcli")
    ed = biv_phantom()
    es = biv_end_systole(ed)
    out = {}
    for name, ph in (("ed", ed), ("es", es)):
        files = _write(ph, str(root / f"in_{name}"))
        out[name] = root / name
        assert main(["fit", *files, *LABELS, "--template", "biv", "--out", str(out[name])]) == 0
    return out, ed, es


def test_template_biv_writes_both_surfaces_with_regions(tmp_path, capsys):
    out = tmp_path / "biv.ply"
    rc, text, _ = run(["template", "--kind", "biv", "--faces", "2000", "--out", out, "--json"], capsys)
    assert rc == 0
    info = json.loads(text)
    assert info["kind"] == "biv" and info["gar"] >= 0.95 and 3000 <= info["faces"] <= 12000
    m = read_mesh(out)
    assert set(np.unique(m.vertex_attributes["region"]).astype(int)) == {0, 1, 2, 3, 4, 5}


@pytest.mark.slow
def test_fit_and_clinical_of_both_ventricles(fits, capsys):
    out, ed, es = fits
    for name in ("ed", "es"):
        assert {"mesh.ply", "lv_endo.ply", "rv_endo.ply", "epi.ply", "lv_myocardium.ply"} <= set(os.listdir(out[name]))
    rc, text, _ = run(["clinical", "--ed", out["ed"], "--es", out["es"]], capsys)
    assert rc == 0
    m = json.loads(text)
    truth_ef = 100 * (1 - es.rv_volume_ml() / ed.rv_volume_ml())  # 52.3 %
    # measured through the NIfTI files: RVEDV +0.1 %, RVESV +3.0 %, RVEF -1.4 points (in memory +1.4 %, -0.6)
    assert m["rvedv_ml"] == pytest.approx(ed.rv_volume_ml(), rel=0.01)
    assert m["rvesv_ml"] == pytest.approx(es.rv_volume_ml(), rel=0.035)
    assert abs(m["rvef_pct"] - truth_ef) < 2.0
    assert m["rvsv_ml"] == pytest.approx(m["rvedv_ml"] - m["rvesv_ml"])
    assert -40 < m["rv_gls_pct"] < -5
    assert abs(m["ef_pct"] - 100 * (1 - es.cavity_volume_ml / ed.cavity_volume_ml)) < 3.0


@pytest.mark.slow
def test_clinical_refuses_a_biv_and_an_lv_fit_together(fits, tmp_path, capsys):
    from meshrecon.lv.sample_data import sample_paths

    out, _, _ = fits
    lv = tmp_path / "lv"
    assert main(["fit", sample_paths()["es_sax"], "--preset", "ukbb", "--quiet", "--out", str(lv)]) == 0
    rc, _, err = run(["clinical", "--ed", out["ed"], "--es", lv], capsys)
    assert rc != 0 and "one is a biventricular fit" in one_line_error(err, "clinical")


@pytest.mark.parametrize("command", ["fit", "cycle"])
def test_template_biv_without_the_rv_label_is_an_error(tmp_path, capsys, command):
    ph = biv_phantom()
    if command == "fit":
        files = _write(ph, str(tmp_path / "in"))
    else:
        files = [str(tmp_path / "sax.nii.gz")]
        write_cine(files[0], cine_stack([ph, ph], n_slices=4, fov=FOV))
    rc, _, err = run([command, *files, "--myo", "2", "--template", "biv", "--out", tmp_path / "o"], capsys)
    assert rc != 0 and "needs the RV cavity's label value" in one_line_error(err, command)
    assert not os.path.exists(tmp_path / "o")


@pytest.mark.slow
def test_cycle_of_both_ventricles(tmp_path, capsys):
    phs = biv_cycle(biv_phantom(), n_frames=8)
    frames = [0, 3]  # ED and the frame nearest ES (0.35 of 8 frames)
    files = [str(tmp_path / "sax.nii.gz"), str(tmp_path / "4ch.nii.gz")]
    write_cine(files[0], cine_stack(phs, n_slices=10, fov=FOV))
    write_cine(files[1], cine_lax(phs, "4ch", fov=FOV))
    out = tmp_path / "cyc"
    rc, text, _ = run(["cycle", *files, *LABELS, "--template", "biv", "--frames", "0,3", "--no-animation", "--out", out],
                      capsys)
    assert rc == 0 and "RVEF" in text
    with open(out / "report.json") as fh:
        rep = json.load(fh)
    truth = [phs[f].rv_volume_ml() for f in frames]
    got = [row["rv_ml"] for row in rep["frames"]]
    np.testing.assert_allclose(got, truth, rtol=0.03)
    assert abs(rep["rvef_pct"] - 100 * (1 - truth[1] / truth[0])) < 3.0
    assert sorted(os.listdir(out / "frames")) == ["mesh_000.ply", "mesh_003.ply", "rv_000.ply", "rv_003.ply"]
    with open(out / "curves.csv") as fh:
        assert fh.readline().strip().endswith("rv_ml,rv_gls_pct")
