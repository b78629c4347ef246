"""Sphinx configuration of the meshrecon documentation (``python3 -m sphinx -W -b html docs docs/_build``)."""

import os
import sys

sys.path.insert(0, os.path.abspath(".."))

import meshrecon  # noqa: E402

project = "meshrecon"
author = "the meshrecon developers"
copyright = "2026, the meshrecon developers"
release = version = meshrecon.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_nb",
]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
html_theme = "furo"
html_title = f"meshrecon {release}"

# API pages: the docstrings are numpydoc; members in source order; a module's own names only
autodoc_default_options = {"members": True, "member-order": "bysource", "undoc-members": False,
                           "imported-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_xref_param_type = False
numpydoc_validation_checks = set()

# notebooks: rendered as stored (outputs stripped) unless MESHRECON_DOCS_EXECUTE=1 runs them
nb_execution_mode = "force" if os.environ.get("MESHRECON_DOCS_EXECUTE") == "1" else "off"
nb_execution_timeout = 600
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]
# the navigation holds the pages and their headings, not every documented function: furo builds that tree
# for every page (and every highlighted source page), which with the objects in it took half the build
toc_object_entries = False
