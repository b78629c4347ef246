"""The README's Python examples run (in a temporary folder: one writes a fit folder), and it names the set-up."""

import os
import re
from _paths import ROOT

README = os.path.join(ROOT, "README.md")


def _read(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def test_readme_python_examples_run(capsys, tmp_path, monkeypatch):
    text = _read(README)
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 2
    monkeypatch.chdir(tmp_path)
    for b in blocks:
        exec(compile(b, "README.md", "exec"), {})
    out = capsys.readouterr().out
    assert "PASSED" in out  # the gradient check
    assert (tmp_path / "my_fit" / "mesh.ply").is_file() and (tmp_path / "my_fit" / "report.json").is_file()


def test_readme_is_short_and_names_the_two_commands():
    text = _read(README)
    assert len(text.splitlines()) <= 170  # the reference lives in docs/
    assert "./setup.sh" in text and "python3 -m pytest" in text
    ci = _read(os.path.join(os.path.dirname(README), ".ci", "run"))
    assert "./setup.sh" in ci and "python3 -m pytest" in ci


def test_readme_links_resolve():
    root = os.path.dirname(README)
    for target in re.findall(r"\]\(([^)#:]+)\)", _read(README)):
        assert os.path.exists(os.path.join(root, target)), target
