"""meshrecon template, fit and demo: every output, overwrite rules, bad inputs, interrupts."""

import json
import os

import numpy as np
import pytest

from meshrecon.cli import main
from meshrecon.io.meshes import read_mesh
from meshrecon.io.volumes import read_labels
from meshrecon.evaluation.metrics import mesh_dice
from meshrecon.lv.sample_data import sample_paths


@pytest.fixture(scope="module")
def samples():
    return sample_paths()


@pytest.fixture(scope="module")
def fitted(tmp_path_factory, samples):
    out = tmp_path_factory.mktemp("fit") / "out"
    rc = main(["fit", samples["ed_sax"], samples["ed_lax_4ch"], "--preset", "ukbb", "--quiet", "--out", str(out)])
    return rc, out


def test_fit_writes_all_outputs(fitted, samples):
    rc, out = fitted
    assert rc == 0
    assert sorted(os.listdir(out)) == ["mesh.ply", "overlay.png", "params.npz", "report.html", "report.json"]
    with open(out / "report.json") as fh:
        rep = json.load(fh)
    # measured: Dice on the labelled points 0.9891, GAR 0.9985, 3-D Dice 0.9761, rim tilt 0.5 degrees
    assert rep["dice"]["overall"] > 0.984 and rep["gar"] >= 0.99 and rep["mesh"]["self_intersections"] == 0
    assert set(rep["dice"]["per_input"]) == {"ed_sax.nii.gz", "ed_lax_4ch.nii.gz"}
    assert rep["options"]["myo"] == 2 and rep["options"]["cavity"] == 1 and rep["options"]["rv"] == 3
    assert {"meshrecon", "numpy", "nlopt", "libigl"} <= set(rep["versions"])
    assert rep["volumes"]["myocardium_ml"] > 50 and rep["volumes"]["cavity_ml"] > 50
    assert all(s["seconds"] >= 0 for s in rep["stages"]) and "total" in rep["seconds"]
    m = read_mesh(out / "mesh.ply")
    assert "region" in m.vertex_attributes
    # world mm: the mesh overlays the input
    truth = read_labels(samples["ed_dense_truth"])
    assert mesh_dice(m.V, m.F, truth, 2) > 0.971
    p = np.load(out / "params.npz")
    assert p["phi"].shape[1] == 3 and abs(np.linalg.norm(p["q"]) - 1) < 1e-9 and str(p["basis_id"])
    # the long-axis plane images the base: the rim's lift was fitted (one plane: no plane estimate to start from)
    assert rep["options"]["base"] == "fit" and rep["base"]["estimate"] is None and p["base_lift"].shape == (3,)
    assert rep["base"]["lift_mm"] == pytest.approx(p["base_lift"].tolist(), abs=1e-3)
    assert rep["base"]["rim_tilt_deg"] < 2.0  # the phantom's base is flat
    assert rep["capacity"]["modes"] == rep["options"]["modes"] == 49 and rep["capacity"]["reasons"]["modes"] != "given"
    assert rep["capacity"]["max_points"] == rep["options"]["max_points"] >= 16000
    png = (out / "overlay.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 5000


def test_base_option_reaches_the_fit(tmp_path, samples, monkeypatch):
    import meshrecon.fitting as fitmod

    seen = {}

    def capture(volumes, options):
        seen["base"] = options.base
        raise KeyboardInterrupt

    monkeypatch.setattr(fitmod, "fit_labels", capture)
    rc = main(["fit", samples["ed_sax"], "--preset", "ukbb", "--quiet", "--base", "none", "--out", str(tmp_path / "o")])
    assert rc == 130 and seen == {"base": "none"} and not os.listdir(tmp_path)


def test_existing_output_needs_force(fitted, samples, capsys):
    rc, out = fitted
    before = (out / "report.json").read_bytes()
    assert main(["fit", samples["ed_sax"], "--myo", "2", "--quiet", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "report.json").read_bytes() == before


@pytest.mark.parametrize(
    "args, message",
    [
        (["--myo", "9"], "label value 9 not present"),
        (["--cavity", "1"], "--myo: the myocardium label value is required"),
        (["--myo", "2", "--template", "nope.ply"], "no such mesh file"),
        (["--myo", "2", "--faces", "10"], "faces"),
    ],
)
def test_bad_input_exits_nonzero_and_writes_nothing(tmp_path, samples, capsys, args, message):
    out = tmp_path / "o"
    assert main(["fit", samples["ed_sax"], *args, "--quiet", "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists() and os.listdir(tmp_path) == []


def test_unreadable_input(tmp_path, capsys):
    bad = tmp_path / "x.nii.gz"
    bad.write_bytes(b"garbage")
    assert main(["fit", str(bad), "--myo", "2", "--out", str(tmp_path / "o")]) == 2
    assert "not a readable NIfTI" in capsys.readouterr().err


def test_interrupted_fit_leaves_nothing(tmp_path, samples, monkeypatch, capsys):
    import meshrecon.fitting as fitmod  # where the CLI looks fit_labels up

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(fitmod, "fit_labels", interrupted)
    assert main(["fit", samples["ed_sax"], "--myo", "2", "--quiet", "--out", str(tmp_path / "o")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_interrupt_while_writing_leaves_nothing(tmp_path, samples, monkeypatch):
    import meshrecon.viz.overlay as ov

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(ov, "slice_overlay", boom)
    assert main(["fit", samples["ed_sax"], "--myo", "2", "--quiet", "--out", str(tmp_path / "o")]) == 130
    assert os.listdir(tmp_path) == []


@pytest.mark.slow
def test_demo_runs_end_to_end(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "3-D Dice against the dense truth" in out and "GAR" in out and "time" in out
    import re

    dice = float(re.search(r"3-D Dice against the dense truth: ([0-9.]+)", out).group(1))
    assert dice >= 0.974, out  # measured 0.9786 (the README's five-slice row)
    assert (tmp_path / "meshrecon-demo" / "mesh.ply").exists()
    assert "render.png" in out
    rep = json.loads((tmp_path / "meshrecon-demo" / "report.json").read_text())
    assert rep["outputs"]["render"] == "render.png" and rep["outputs"]["render_backend"] == "open3d"
    assert (tmp_path / "meshrecon-demo" / "render.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["demo", "--quiet", "--no-render"]) == 0  # a second run picks a new folder
    assert (tmp_path / "meshrecon-demo-2" / "report.json").exists()
    assert not (tmp_path / "meshrecon-demo-2" / "render.png").exists()
