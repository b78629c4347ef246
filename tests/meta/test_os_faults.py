"""Cause A of the hostile trial: OS and memory errors end in one line, and are found before the work."""

import json
import os

import numpy as np
import pytest

from _cli import LABELS, SAMPLES, entries, mk, one_line_error, read_only_folder, run

TEMPLATE = SAMPLES["lv_template_2000"] if "lv_template_2000" in SAMPLES else os.path.join(
    os.path.dirname(SAMPLES["ed_sax"]), "lv_template_2000.ply")


def _no_fit(monkeypatch):
    import meshrecon.fitting as fitmod  # where the CLI looks fit_labels up

    def fail(*a, **k):
        raise AssertionError("the fit ran although the output cannot be written")

    monkeypatch.setattr(fitmod, "fit_labels", fail)


@pytest.mark.parametrize("command", ["fit", "template", "render", "evaluate"])
def test_read_only_output_folder(tmp_path, capsys, monkeypatch, command):
    _no_fit(monkeypatch)
    with read_only_folder(tmp_path / "ro") as ro:
        argv = {
            "fit": ["fit", SAMPLES["ed_sax"], *LABELS, "--out", f"{ro}/o"],
            "template": ["template", "--faces", "800", "--out", f"{ro}/t.ply"],
            "render": ["render", TEMPLATE, "--backend", "matplotlib", "--out", f"{ro}/r.png"],
            "evaluate": ["evaluate", TEMPLATE, "--truth", SAMPLES["ed_dense_truth"], "--label", "2",
                         "--json", f"{ro}/e.json"],
        }[command]
        rc, out, err = run(argv, capsys)
        assert rc == 2
        line = one_line_error(err, command)
        assert "is not writable" in line and ro in line
        assert entries(ro) == []


@pytest.mark.parametrize("command", ["render", "evaluate"])
def test_output_file_that_is_a_folder(tmp_path, capsys, command):
    d = tmp_path / "existing"
    d.mkdir()
    argv = (["render", TEMPLATE, "--backend", "matplotlib", "--out", d] if command == "render" else
            ["evaluate", TEMPLATE, "--truth", SAMPLES["ed_dense_truth"], "--label", "2", "--json", d])
    rc, out, err = run(argv, capsys)
    assert rc == 2
    assert "is a folder; expected a file name" in one_line_error(err, command)
    assert entries(d) == [] and entries(tmp_path) == ["existing"]


def test_missing_parent_folder_is_reported_before_the_fit(tmp_path, capsys, monkeypatch):
    _no_fit(monkeypatch)
    rc, out, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", tmp_path / "no" / "such" / "o"], capsys)
    assert rc == 2
    assert "does not exist" in one_line_error(err, "fit")
    assert entries(tmp_path) == []


def test_huge_label_values_and_reader_notes(tmp_path, capsys):
    """A label value of 2**40 (no table sized by it), stored as float with 0.9999 rounding notes."""
    def change(d, A):
        d = d.astype(np.float64)
        d[d == 3] = 2.0**40
        d[d == 1] = 0.99995  # header scaling artefacts: rounded, with a note
        return d, A

    src = mk(tmp_path / "b.nii.gz", change)
    out = tmp_path / "o"
    rc, stdout, err = run(["fit", src, "--myo", "2", "--cavity", "1", "--rv", str(2**40), "--quiet", "--out", out],
                          capsys)
    assert rc == 0, err
    assert "Traceback" not in err
    assert "warning: b.nii.gz: rounded floating-point labels to integers" in err
    rep = json.loads((out / "report.json").read_text())
    assert any("rounded floating-point labels" in w for w in rep["warnings"])
    assert (out / "overlay.png").stat().st_size > 5000
    assert entries(tmp_path) == ["b.nii.gz", "o"]


def test_output_under_a_file_is_refused(tmp_path, capsys, monkeypatch):
    _no_fit(monkeypatch)
    f = tmp_path / "file"
    f.write_text("x")
    rc, out, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", f / "o"], capsys)
    assert rc == 2 and "is not a folder" in one_line_error(err, "fit")
    assert entries(tmp_path) == ["file"]
