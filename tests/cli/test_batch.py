"""The batch commands' errors."""

from meshrecon.cli import main

from _cli import one_line_error


def test_cli_batch_errors(tmp_path, capsys):
    assert main(["batch", "run", str(tmp_path / "none.csv"), "--out", str(tmp_path / "o")]) == 2
    assert "no such manifest file" in one_line_error(capsys.readouterr().err, "batch")
    assert main(["batch", "scan", str(tmp_path), "--layout", "ukbb", "--out", str(tmp_path / "m.csv")]) == 2
    assert "no subject in the ukbb layout" in one_line_error(capsys.readouterr().err, "batch")
    assert not (tmp_path / "o").exists() and not (tmp_path / "m.csv").exists()
