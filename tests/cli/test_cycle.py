"""meshrecon cycle: a dynamic phantom end to end, and what is refused before any file is written."""

import json

import numpy as np
import pandas as pd
import pytest

from meshrecon.cycle import fit_cycle
from meshrecon.fitting import FitOptions
from meshrecon.io.cine import write_cine
from meshrecon.io.meshes import read_mesh
from meshrecon.lv.phantoms import cardiac_cycle, cine_lax, cine_stack, cycle_strains

from _cli import LABELS, entries, one_line_error, run


@pytest.fixture(scope="module")
def cine_files(tmp_path_factory, ed):
    d = tmp_path_factory.mktemp("cine")
    ph = cardiac_cycle(ed, 6)
    write_cine(d / "sax.nii.gz", cine_stack(ph, n_slices=8), time_step_ms=50.0)
    write_cine(d / "lax_4ch.nii.gz", cine_lax(ph, "4ch"), time_step_ms=50.0)
    write_cine(d / "lax_3frames.nii.gz", cine_lax(ph[:3], "2ch"))
    return d, ph


@pytest.mark.slow
def test_cycle_of_the_dynamic_phantom(cine_files, tmp_path, capsys):
    d, ph = cine_files
    out = tmp_path / "cycle"
    rc, stdout, err = run(["cycle", d / "sax.nii.gz", d / "lax_4ch.nii.gz", *LABELS, "--out", out], capsys)
    assert rc == 0, err
    assert "ED frame 0, ES frame 2" in stdout
    rep = json.loads((out / "report.json").read_text())
    cav = np.array([p.cavity_volume_ml for p in ph])
    assert rep["ed_frame"] == 0 and rep["es_frame"] == 2
    fitted = np.array([f["cavity_ml"] for f in rep["frames"]])
    # measured: cavities -2.6 to +0.3 %, EF 52.90 for 54.15, wall volume range 0.12 %, GLS -13.43 for
    # -14.24, GCS -27.71 for -27.84 (analytic), thickening >= 31 % (apex 8.3 %)
    assert np.all(np.abs(fitted / cav - 1) < 0.031), fitted / cav - 1
    assert rep["ef_pct"] == pytest.approx(100 * (cav[0] - cav[2]) / cav[0], abs=1.7)
    assert rep["myocardium_ml_range_pct"] < 0.5  # incompressibility
    assert rep["self_intersecting_frames"] == [] and all(f["self_intersections"] == 0 for f in rep["frames"])
    assert "intersects itself" not in err
    exact = cycle_strains(ph)
    assert rep["gls_pct"] == pytest.approx(exact["gls_endo"].min(), abs=1.2)
    assert rep["gcs_pct"] == pytest.approx(exact["gcs_endo"].min(), abs=0.6)
    curves = pd.read_csv(out / "curves.csv")
    assert list(curves["frame"]) == list(range(6)) and list(curves["time_ms"]) == [50.0 * k for k in range(6)]
    assert {"cavity_ml", "myocardium_ml", "gls_endo_pct", "gcs_mid_pct"} <= set(curves.columns)
    z = np.load(out / "cycle.npz")
    assert z["vertices"].shape == (6, 1005, 3) and z["phi"].shape[0] == 6
    meshes = [read_mesh(out / "frames" / f"mesh_{k:03d}.ply") for k in range(6)]
    assert all(np.array_equal(m.F, meshes[0].F) for m in meshes)  # one connectivity
    np.testing.assert_allclose(meshes[2].V, z["vertices"][2], atol=1e-4)
    assert (out / "animation.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert (out / "curves.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "bullseye.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    aha = rep["aha"]
    assert [a["segment"] for a in aha] == list(range(1, 18))
    # the phantom's wall thickens everywhere from ED to ES (constant volume, smaller cavity)
    assert all(a["thickening_pct"] > 25 for a in aha[:16]) and aha[16]["thickening_pct"] > 4
    assert all(a["thickness_es_mm"] > a["thickness_ed_mm"] for a in aha)
    assert all(a["circumferential_es_pct"] < 0 for a in aha)
    assert entries(tmp_path) == ["cycle"]  # nothing hidden left


def test_refusals_write_nothing(cine_files, tmp_path, capsys):
    d, _ = cine_files
    out = tmp_path / "o"
    cases = [
        ([d / "sax.nii.gz", d / "lax_3frames.nii.gz"], [], "same number of frames; found sax.nii.gz 6, lax_3frames.nii.gz 3"),
        ([d / "sax.nii.gz"], ["--frames", "0:40:x"], "--frames: expected start:stop:step"),
        ([d / "sax.nii.gz"], ["--frames", "0:4", "--es", "5"], "--es: frame 5 is not among the selected frames"),
        ([d / "sax.nii.gz"], ["--frames", "2"], "selects 1 frame(s); a cycle needs at least two"),
    ]
    for inputs, extra, msg in cases:
        rc, _, err = run(["cycle", *inputs, *LABELS, *extra, "--out", out], capsys)
        assert rc == 2 and msg in one_line_error(err, "cycle"), err
    assert entries(tmp_path) == []
    with pytest.raises(ValueError, match="frames: a cycle needs at least two frames"):
        fit_cycle([[None]], FitOptions(myo=2), frames=[0])
    with pytest.raises(ValueError, match="every view must have the same number of frames; found 2, 1"):
        fit_cycle([[None, None], [None]], FitOptions(myo=2))
