"""The documentation builds strictly (every warning an error), and covers the package: every module has its
section in the API reference, every notebook its page in the gallery, every guide page its place."""

import os
import pkgutil
import re
import subprocess
import sys

import pytest

import meshrecon
from _paths import ROOT

DOCS = os.path.join(ROOT, "docs")


def _text(*parts):
    with open(os.path.join(DOCS, *parts), encoding="utf-8") as fh:
        return fh.read()


def _modules():
    names = ["meshrecon"]
    for info in pkgutil.walk_packages(meshrecon.__path__, "meshrecon."):
        if not any(part.startswith("_") for part in info.name.split(".")[1:]):
            names.append(info.name)
    return names


def test_every_module_has_its_section_in_the_api_reference():
    api = "".join(_text("api", f) for f in os.listdir(os.path.join(DOCS, "api")) if f.endswith(".md"))
    documented = set(re.findall(r"^\.\. automodule:: (\S+)$", api, re.M))
    missing = sorted(set(_modules()) - documented)
    assert not missing, f"modules without an API section (add them to docs/api/): {missing}"


def test_every_notebook_and_page_is_in_the_toctree():
    index = _text("index.md")
    for nb in sorted(os.listdir(os.path.join(ROOT, "notebooks"))):
        if nb.endswith(".ipynb"):
            assert f"notebooks/{nb[:-6]}" in index, nb
    for page in sorted(os.listdir(os.path.join(DOCS, "guide"))):
        assert f"guide/{page[:-3]}" in index, page


@pytest.mark.slow
def test_the_docs_build_strictly(tmp_path):
    """``sphinx -W``: a broken cross-reference, a docstring that does not parse, a page outside the toctree or a
    notebook that does not render fails the build."""
    proc = subprocess.run([sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html", DOCS,
                           str(tmp_path / "html")], cwd=ROOT, capture_output=True, text=True, timeout=900,
                          env={**os.environ, "MESHRECON_DOCS_EXECUTE": "0"})
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    html = tmp_path / "html"
    api = (html / "api" / "fitting.html").read_text(encoding="utf-8")
    assert "fit_labels" in api and "RimHeightTerm" in api  # generated from the docstrings
    assert (html / "notebooks" / "01_quickstart.html").is_file() and (html / "method.html").is_file()
    assert "\\partial L" in (html / "method.html").read_text(encoding="utf-8")  # the derivations, as TeX for MathJax
