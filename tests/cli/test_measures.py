"""meshrecon evaluate, clinical, baselines and benchmark."""

import csv
import json

import pytest

from meshrecon.cli import main
from meshrecon.io.meshes import read_mesh
from meshrecon.lv.sample_data import sample_paths
from _paths import ROOT


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    p = sample_paths()
    root = tmp_path_factory.mktemp("clin")
    for phase in ("ed", "es"):
        rc = main(["fit", p[f"{phase}_sax"], p[f"{phase}_lax_4ch"], p[f"{phase}_lax_2ch"], "--preset", "ukbb",
                   "--quiet", "--out", str(root / phase)])
        assert rc == 0
    return root


def _documented_comparison_rows() -> dict:
    """``{(case, method): {column: value}}`` of the comparison table in ``docs/benchmarks.md``."""
    import os

    with open(os.path.join(ROOT, "docs", "benchmarks.md"), encoding="utf-8") as fh:
        text = fh.read()
    head = "| case | method | 3-D Dice | SAX Dice | LAX Dice |"
    lines = text[text.index(head):].splitlines()[2:]
    out = {}
    for line in lines:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        out[(cells[0], cells[1])] = {"dice_3d": float(cells[2]), "sax_dice": float(cells[3]),
                                     "lax_dice": float(cells[4]), "gar": float(cells[9]), "faces": int(cells[10])}
    assert len(out) == 18, sorted(out)
    return out


def test_evaluate_prints_json(fits, capsys, tmp_path):
    p = sample_paths()
    out = tmp_path / "e.json"
    assert main(["evaluate", str(fits / "ed" / "mesh.ply"), "--truth", p["ed_dense_truth"], "--label", "2",
                 "--slices", p["ed_lax_4ch"], "--json", str(out)]) == 0
    rep = json.loads(capsys.readouterr().out)
    # measured: 3-D Dice 0.9819, HD95 0.60 mm
    assert rep["dice_3d"] > 0.977 and rep["hd95_mm"] < 0.9 and not rep["quality"]["self_intersecting"]
    assert json.loads(out.read_text()) == rep
    assert main(["evaluate", str(fits / "ed" / "mesh.ply"), "--truth", p["ed_dense_truth"], "--label", "9"]) == 2
    assert "label value 9 not present" in capsys.readouterr().err


def test_clinical_prints_json_and_csv(fits, capsys, tmp_path):
    c = tmp_path / "c.csv"
    assert main(["clinical", "--ed", str(fits / "ed"), "--es", str(fits / "es"), "--csv", str(c)]) == 0
    out = json.loads(capsys.readouterr().out)
    # the samples' phantoms: EF 54.38 %, EDV 102.66 ml, ESV 46.83 ml, endocardial GLS -14.32 %, GCS -28 %
    # (analytic); measured EF 53.55, EDV 101.0, ESV 46.9, GLS -14.47, GCS -25.74
    assert out["ef_pct"] == pytest.approx(54.38, abs=1.3)
    assert out["edv_ml"] == pytest.approx(102.66, rel=0.025) and out["esv_ml"] == pytest.approx(46.83, rel=0.02)
    assert out["gls_pct"] == pytest.approx(-14.32, abs=1.0) and out["gcs_pct"] == pytest.approx(-28.0, abs=3.0)
    with c.open() as fh:
        row = next(csv.DictReader(fh))
    assert float(row["edv_ml"]) == pytest.approx(out["edv_ml"])
    assert main(["clinical", "--ed", str(fits / "ed"), "--es", str(tmp_path)]) != 0


@pytest.mark.slow
def test_baselines_from_the_command_line(tmp_path, capsys):
    p = sample_paths()
    assert main(["baseline", "mc", p["ed_sax"], "--myo", "2", "--smooth", "--out", str(tmp_path / "mc.ply")]) == 0
    assert "Taubin" in capsys.readouterr().out
    assert read_mesh(tmp_path / "mc.ply").F.shape[0] > 1000
    assert main(["baseline", "coord", p["ed_sax"], "--preset", "ukbb", "--quiet", "--out", str(tmp_path / "coord")]) == 0
    with open(tmp_path / "coord" / "report.json") as fh:
        assert json.load(fh)["options"]["model"] == "coord"


@pytest.mark.slow
def test_benchmark_writes_markdown_and_csv(tmp_path, capsys):
    # the quadrature rows (36 and 30 s here with 4-wide vectors) are left out: their fits, with this
    # schedule and on this case, are test_fit_quadratures' (converged, Dice against the signed distance)
    methods = ["Interp+MC", "Interp+MC+SM", "Coord+DVS", "GHD+DVS"]
    assert main(["benchmark", "--cases", "sparse-5", "--quiet", "--out", str(tmp_path / "b"), "--methods", *methods]) == 0
    md = (tmp_path / "b" / "comparison.md").read_text()
    with (tmp_path / "b" / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["method"] for r in rows] == methods
    assert [r["converged"] for r in rows[:2]] == ["", ""] and rows[3]["converged"] == "yes"
    ghd = next(r for r in rows if r["method"] == "GHD+DVS")
    sm = next(r for r in rows if r["method"] == "Interp+MC+SM")
    assert float(ghd["dice_3d"]) >= float(sm["dice_3d"]) + 0.10 and float(ghd["gar"]) >= 0.99
    assert "| sparse-5 | GHD+DVS |" in md
    # the documented comparison table (docs/benchmarks.md) is this command's output: its sparse-5 rows match
    documented = _documented_comparison_rows()
    for r in rows:
        want = documented[("sparse-5", r["method"])]
        for col, tol in (("dice_3d", 0.005), ("sax_dice", 0.005), ("lax_dice", 0.005), ("gar", 0.003)):
            assert float(r[col]) == pytest.approx(want[col], abs=tol), (r["method"], col, r[col], want[col])
        assert int(r["faces"]) == want["faces"]


