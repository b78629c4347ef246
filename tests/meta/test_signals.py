"""Cause B of the hostile trial: SIGTERM and SIGINT while writing, and --force onto a file, leave nothing behind."""

import os
import signal
import time

import pytest

from _cli import LABELS, SAMPLES, cli_process, entries, run


def _signal_while_writing(tmp_path, signum, out_name="o"):
    """Start a fit, wait until its hidden temporary output folder exists, send ``signum``."""
    out = tmp_path / out_name
    proc = cli_process(["fit", SAMPLES["ed_sax"], *LABELS, "--render", "--force", "--out", out])
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if any(e.startswith(f".{out_name}.") for e in os.listdir(tmp_path)):
                break
            time.sleep(0.005)
        else:
            pytest.fail("the fit never started writing (or finished before it could be interrupted)")
        time.sleep(0.2)  # inside the writing: overlay and render take seconds
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    return proc.returncode, err


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT], ids=["SIGTERM", "SIGINT"])
def test_signal_while_writing_leaves_nothing(tmp_path, signum):
    rc, err = _signal_while_writing(tmp_path, signum)
    assert rc == 128 + signum, err
    assert "Traceback" not in err
    assert f"interrupted ({signal.Signals(signum).name}); nothing was written" in err
    assert entries(tmp_path) == []


@pytest.mark.slow
def test_signal_keeps_the_old_output_and_force_replaces_a_file(tmp_path, capsys):
    old = tmp_path / "o"
    old.write_text("an old file of that name\n")
    rc, err = _signal_while_writing(tmp_path, signal.SIGTERM)
    assert rc == 143, err
    assert entries(tmp_path) == ["o"] and old.read_text() == "an old file of that name\n"
    rc, out, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--force", "--out", old], capsys)
    assert rc == 0, err
    assert entries(tmp_path) == ["o"] and old.is_dir()
    assert entries(old) == ["mesh.ply", "overlay.png", "params.npz", "report.html", "report.json"]


def test_existing_file_without_force_is_refused_before_the_fit(tmp_path, capsys):
    old = tmp_path / "o"
    old.write_text("x")
    rc, out, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", old], capsys)
    assert rc == 2 and "a file of that name exists; pass --force" in err
    assert entries(tmp_path) == ["o"]
