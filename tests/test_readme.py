"""The README's self-contained Python examples run."""

import os
import re

README = os.path.join(os.path.dirname(__file__), "..", "README.md")


def _read(path):
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def test_readme_python_example_runs(capsys):
    text = _read(README)
    blocks = [b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "read_labels(" not in b]
    assert len(blocks) >= 2
    for b in blocks:
        exec(compile(b, "README.md", "exec"), {})
    assert "PASSED" in capsys.readouterr().out


def test_readme_names_the_two_commands():
    text = _read(README)
    assert "./setup.sh" in text and "python3 -m pytest" in text
    ci = _read(os.path.join(os.path.dirname(README), ".ci", "run"))
    assert "./setup.sh" in ci and "python3 -m pytest" in ci
