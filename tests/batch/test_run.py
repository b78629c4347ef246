"""Cohorts on a real Dask LocalCluster: failures as rows, lost workers, interrupts, resume."""

import os
import signal
import time

import pandas as pd
import pytest

from meshrecon.batch import run_batch
from meshrecon.cli import main

from _cli import FAST_SUBJECT, cli_process


@pytest.mark.slow
def test_run_failures_become_rows_and_rerun_reuses(cohort, tmp_path, capsys):
    _, truth = cohort
    manifest, out = _fast_manifest(cohort, tmp_path)
    rc = main(["batch", "run", str(manifest), "--out", str(out), "--workers", "2", "--quiet"])
    assert rc == 1  # not every subject succeeded
    cap = capsys.readouterr()
    assert "Dask dashboard at http://" in cap.out and "2 of 4 subjects ok (4 computed, 0 already done)" in cap.out
    t = pd.read_csv(out / "summary.csv")
    cols = ("subject,status,reason,edv_ml,esv_ml,sv_ml,ef_pct,lv_mass_g,gls_pct,gcs_pct,rvedv_ml,rvesv_ml,rvef_pct,dice_ed,"
            "dice_es,gar,seconds")
    assert list(t.columns[:17]) == cols.split(",")
    assert list(t["status"]) == ["ok", "ok", "failed", "failed"]
    assert "seg_sa_ES.nii.gz: not a readable NIfTI file" in t["reason"][2]
    assert "label value 2 not present" in t["reason"][3]
    for _, r in t[t["status"] == "ok"].iterrows():
        assert r["ef_pct"] == pytest.approx(truth[r["subject"]][2], abs=3.0)
    assert (out / "summary.png").read_bytes()[:4] == b"\x89PNG"
    assert sorted(os.listdir(out / "ID0001")) == ["clinical.json", "done.json", "ed", "es", "thumb.png"]
    assert (out / "ID0001" / "ed" / "report.html").is_file() and (out / "index.html").is_file()
    assert not (out / "ID0003").exists() and not any(n.startswith(".") for n in os.listdir(out))
    res = run_batch(manifest, out, workers=1, progress=False)
    assert (res.computed, res.reused) == (2, 2)  # the done subjects are not recomputed
    assert list(res.summary["status"]) == ["ok", "ok", "failed", "failed"]


def _fast_manifest(cohort, tmp_path, subjects=None):
    """The cohort's manifest (its first ``subjects`` rows) with the fast options: these tests are about the
    machinery, not accuracy."""
    folder, _ = cohort
    df = pd.read_csv(folder / "manifest.csv", keep_default_na=False).iloc[:subjects]
    df["options"] = FAST_SUBJECT
    df.to_csv(tmp_path / "m.csv", index=False)
    return tmp_path / "m.csv", tmp_path / "out"


def _two_subjects(cohort, tmp_path):
    return _fast_manifest(cohort, tmp_path, 2)


def _run_and_act(argv, act, seconds=180):
    """Run the CLI as a child, call ``act(proc)`` until it returns True (bounded), wait for the end."""
    proc = cli_process(argv)
    deadline = time.monotonic() + seconds
    acted = False
    try:
        while time.monotonic() < deadline and proc.poll() is None and not acted:
            acted = act(proc)
            time.sleep(0.05)
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return acted, proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("retries", [0, 1])
def test_retries_is_how_often_a_subject_survives_its_worker_dying(cohort, tmp_path, retries):
    """--retries used to reach Dask's task retries, which never fire (a subject turns its own
    failures into rows); a dead worker fell to the scheduler's default allowed-failures (3)
    whatever --retries said. Now --retries 0: the subject whose worker is killed fails, saying
    so; --retries 1: it is given to another worker and succeeds."""
    import psutil

    manifest, out = _two_subjects(cohort, tmp_path)

    def kill_a_worker(proc):
        if out.exists() and any(n.startswith(".ID") for n in os.listdir(out)):  # a task is writing
            workers = [c for c in psutil.Process(proc.pid).children(recursive=True)
                       if "spawn_main" in " ".join(c.cmdline())]
            if workers:
                workers[0].kill()
                return True
        return False

    killed, rc, err = _run_and_act(["batch", "run", manifest, "--out", out, "--workers", "2", "--quiet",
                                    "--retries", str(retries)], kill_a_worker)
    assert killed, "no worker process was found to kill"
    t = pd.read_csv(out / "summary.csv", keep_default_na=False)
    if retries:
        assert rc == 0, err
        assert list(t["status"]) == ["ok", "ok"]
    else:
        assert rc == 1, err
        assert sorted(t["status"]) == ["failed", "ok"]
        reason = t["reason"][t["status"] == "failed"].iloc[0]
        assert reason == "its worker process died once while fitting it (--retries 0)"
        assert f"failed: {reason}" in err
    assert not any(n.startswith(".") for n in os.listdir(out))


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupt_and_resume(cohort, tmp_path, signum):
    manifest, out = _two_subjects(cohort, tmp_path)

    def interrupt_after_one(proc):
        if (out / "ID0001" / "done.json").exists():
            proc.send_signal(signum)
            return True
        return False

    acted, rc, err = _run_and_act(["batch", "run", manifest, "--out", out, "--workers", "1", "--quiet"],
                                  interrupt_after_one)
    assert acted, err
    assert rc == 128 + signum, err
    # no half-written subject, no hidden folder, no summary; the second subject is there only if it
    # finished before the signal was handled (a fit of this size takes well under a second)
    # (and the QC page of the batch so far, with the plotly.js its pages load)
    names = sorted(n for n in os.listdir(out) if n not in ("index.html", "plotly.min.js"))
    assert names in (["ID0001"], ["ID0001", "ID0002"]), names
    # the index a running batch can be watched on: written before the first subject, every subject listed
    page = (out / "index.html").read_text(encoding="utf-8")
    assert "running" in page and 'data-subject="ID0002"' in page
    assert all((out / n / "done.json").exists() for n in names)
    # it said "nothing was written" while the finished subjects were (rightly) kept
    assert (f"interrupted ({signal.Signals(signum).name}); {len(names)} complete subject(s) kept in {out}, "
            "nothing half-written; run again to resume") in err
    res = run_batch(manifest, out, workers=1, progress=False)
    assert (res.computed, res.reused) == (2 - len(names), len(names)) and res.all_ok


