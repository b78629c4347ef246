"""A cohort run under hostile input: look-alike subject names, two runs into one folder, manifests
that lie, cluster options that cannot work, outputs altered between runs."""

import json
import os
import time

import numpy as np
import pandas as pd
import pytest

from meshrecon.batch import read_manifest, run_batch, scan_folder, write_manifest
from meshrecon.batch.subject import _clear_leftovers, completed_row, temporaries
from meshrecon.cli import main

from _cli import FAST_SUBJECT, cli_process, entries, one_line_error


@pytest.fixture(scope="module")
def look_alikes(tmp_path_factory):
    """A manifest of subjects ``x.1`` and ``x`` (one's name a prefix of the other's temporary folder)."""
    from meshrecon.lv.phantoms import write_phantom_cohort

    folder = tmp_path_factory.mktemp("lookalikes")
    write_phantom_cohort(str(folder / "data"), 1, seed=3)
    df, _ = scan_folder(folder / "data", "ukbb")
    row = df.iloc[0].to_dict()
    rows = [{**row, "subject": s, "options": FAST_SUBJECT} for s in ("x.1", "x")]
    write_manifest(pd.DataFrame(rows), folder / "m.csv")
    return folder


def test_a_subjects_leftovers_are_its_own_only(tmp_path):
    """Subject x deleted every temporary folder beginning '.x.', x.1's included."""
    import tempfile

    from meshrecon.batch.subject import TEMP_SUFFIX

    mine = [tempfile.mkdtemp(prefix=".x.", suffix=TEMP_SUFFIX, dir=tmp_path) for _ in range(2)]
    others = [tempfile.mkdtemp(prefix=f".{s}.", suffix=TEMP_SUFFIX, dir=tmp_path) for s in ("x.1", "x.2", "x.y.z")]
    (tmp_path / ".x.notours").mkdir()
    (tmp_path / "x").mkdir()
    assert sorted(temporaries(str(tmp_path), ["x"])) == sorted(mine)
    assert sorted(temporaries(str(tmp_path), ["x.1", "x.y.z"])) == sorted([others[0], others[2]])
    _clear_leftovers(str(tmp_path), "x")
    assert all(os.path.isdir(p) for p in others) and not any(os.path.exists(p) for p in mine)
    assert (tmp_path / ".x.notours").is_dir() and (tmp_path / "x").is_dir()


@pytest.mark.slow
def test_look_alike_subjects_a_locked_output_and_a_resume_that_checks_the_outputs(look_alikes, capsys):
    folder = look_alikes
    out = folder / "out"
    manifest = folder / "m.csv"
    # a first run in a child process; a second into the same --out while it holds the lock
    proc = cli_process(["batch", "run", manifest, "--out", out, "--workers", "2", "--quiet"])
    try:
        deadline = time.monotonic() + 120
        while not (out / ".meshrecon-batch.lock").exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert main(["batch", "run", str(manifest), "--out", str(out), "--quiet"]) == 2
        line = one_line_error(capsys.readouterr().err, "batch")
        assert "another batch run (pid " in line and "is writing there" in line
        _, err = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err  # both look-alikes fitted: x did not delete x.1's temporary folder
    t = pd.read_csv(out / "summary.csv")
    assert list(t["subject"]) == ["x.1", "x"] and list(t["status"]) == ["ok", "ok"]
    parquet = ["summary.parquet"] if (out / "summary.parquet").exists() else []
    assert entries(out) == ["index.html", "plotly.min.js", "summary.csv", "summary.png", "x", "x.1"] + parquet
    # the resume trusted done.json alone: delete one output, corrupt another
    (out / "x" / "ed" / "mesh.ply").unlink()
    (out / "x.1" / "clinical.json").write_text('{"edv_ml": 1}')
    done = json.loads((out / "x" / "done.json").read_text())
    assert "ed/mesh.ply" in done["outputs"] and len(done["outputs"]["ed/mesh.ply"][1]) == 64  # size, SHA-256
    notes = []
    res = run_batch(manifest, out, workers=2, progress=False, on_note=notes.append)
    assert (res.computed, res.reused) == (2, 0) and res.all_ok
    assert sorted(notes) == ["x.1: clinical.json has changed since it was written; recomputing",
                             "x: ed/mesh.ply is missing; recomputing"]
    assert (out / "x" / "ed" / "mesh.ply").exists()
    res = run_batch(manifest, out, workers=1, progress=False)
    assert (res.computed, res.reused) == (0, 2)


def test_manifest_names_are_stripped_before_the_duplicate_check_and_reserved_names_refused():
    base = {"ed_sax": ["a.nii.gz", "b.nii.gz"], "preset": ["ukbb"] * 2}
    with pytest.raises(ValueError, match=r"listed twice \(after removing surrounding spaces\): \['A'\]"):
        read_manifest(pd.DataFrame({**base, "subject": ["A", " A "]}))
    for name in ("summary.csv", "Summary.PNG", "summary.parquet", "index.html"):
        with pytest.raises(ValueError, match=f"subject '{name}' has the name of a file the batch writes itself"):
            read_manifest(pd.DataFrame({"subject": [name], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}))
    df = read_manifest(pd.DataFrame({**base, "subject": [" A", "B "], "preset": [" ukbb", "ukbb "]}))
    assert list(df["subject"]) == ["A", "B"] and list(df["preset"]) == ["ukbb", "ukbb"]


def test_a_scanned_manifest_is_read_back_from_anywhere(tmp_path, monkeypatch):
    """scan --out mf/m.csv wrote paths relative to the current folder; run read them relative to mf/."""
    for s in ("ID1", "ID2"):
        (tmp_path / "cohort" / s).mkdir(parents=True)
        for ph in ("ED", "ES"):
            (tmp_path / "cohort" / s / f"seg_sa_{ph}.nii.gz").write_bytes(b"")
    (tmp_path / "mf").mkdir()
    monkeypatch.chdir(tmp_path)
    assert main(["batch", "scan", "cohort", "--layout", "ukbb", "--out", "mf/m.csv"]) == 0
    raw = pd.read_csv(tmp_path / "mf" / "m.csv", keep_default_na=False)
    assert raw["ed_sax"][0] == os.path.join("..", "cohort", "ID1", "seg_sa_ED.nii.gz")  # relative to the manifest
    for cwd in (tmp_path, tmp_path / "mf", tmp_path / "cohort"):
        monkeypatch.chdir(cwd)
        df = read_manifest(os.path.relpath(tmp_path / "mf" / "m.csv"))
        assert all(os.path.isfile(p) for p in list(df["ed_sax"]) + list(df["es_sax"]))


def test_an_output_that_is_a_file_is_named_as_such(tmp_path, capsys):
    """batch run M --out M.csv --force on an existing file said 'pass --force'."""
    pd.DataFrame({"subject": ["a"], "ed_sax": ["a.nii.gz"], "preset": ["ukbb"]}).to_csv(tmp_path / "m.csv", index=False)
    for extra in ([], ["--force"]):
        assert main(["batch", "run", str(tmp_path / "m.csv"), "--out", str(tmp_path / "m.csv"), *extra]) == 2
        line = one_line_error(capsys.readouterr().err, "batch")
        assert "is a file; expected a folder for the subjects and the summary" in line and "pass --force" not in line
    assert entries(tmp_path) == ["m.csv"]


def test_a_done_subject_with_an_older_or_unreadable_marker_is_recomputed(tmp_path):
    row = {"subject": "s", "ed_sax": str(tmp_path / "x.nii.gz")}
    (tmp_path / "s").mkdir()
    why = []
    assert completed_row(str(tmp_path), row, why) is None and why == []  # no marker: not done, nothing to say
    (tmp_path / "s" / "done.json").write_text("{broken")
    assert completed_row(str(tmp_path), row, why) is None and "done.json is unreadable" in why[-1]
    from meshrecon.batch.subject import row_signature

    (tmp_path / "s" / "done.json").write_text(json.dumps({"summary": {"subject": "s"}, "signature": row_signature(row)}))
    assert completed_row(str(tmp_path), row, why) is None and "lists no outputs" in why[-1]
    row2 = dict(row, preset="acdc")
    assert completed_row(str(tmp_path), row2, why) is None and "manifest row or input files changed" in why[-1]
    assert np.all([w.startswith("s: ") for w in why])
