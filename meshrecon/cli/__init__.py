"""The ``meshrecon`` command line: one module per command (or family of commands), the parser and
``main`` in :mod:`meshrecon.cli.main`, what they share in :mod:`meshrecon.cli.common`."""

from .main import Interrupted, build_parser, main

__all__ = ["main", "build_parser", "Interrupted"]
