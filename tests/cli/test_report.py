"""meshrecon report: a fit folder's page rebuilt, and what it refuses."""

import json
import shutil


from _cli import LABELS, SAMPLES, one_line_error, run


def test_meshrecon_report_rebuilds_and_refuses(tmp_path, capsys):
    rc, _, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", tmp_path / "fit"], capsys)
    assert rc == 0, err
    page = tmp_path / "fit" / "report.html"
    page.unlink()
    rc, out, err = run(["report", tmp_path / "fit"], capsys)
    assert rc == 0 and "fit report" in out and page.is_file(), err
    # inputs moved away: the page is still written, saying why it has no overlays
    fit2 = tmp_path / "moved"
    shutil.copytree(tmp_path / "fit", fit2)
    rep = json.loads((fit2 / "report.json").read_text())
    rep["inputs"] = [str(tmp_path / "gone.nii.gz")]
    (fit2 / "report.json").write_text(json.dumps(rep))
    rc, _, err = run(["report", fit2], capsys)
    assert rc == 0, err
    assert "gone.nii.gz are not on disk: no overlays" in (fit2 / "report.html").read_text(encoding="utf-8")
    (tmp_path / "nothing").mkdir()
    for folder, msg in ((tmp_path / "nothing", "expected a fit folder (mesh.ply, report.json), a cycle folder"),
                        (tmp_path / "absent", "absent: no such folder")):
        rc, _, err = run(["report", folder], capsys)
        assert rc == 2 and msg in one_line_error(err, "report"), err
