"""Timing and arguments shared by the benchmark scripts (run as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import os
import time

#: The real-anatomy folder beside the checkout (``../shared/real``).
REAL_ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "shared", "real")


def add_real_root(ap) -> None:
    """``--root``: the folder with the real cases' ``cases.json`` (default ``REAL_ROOT`` or ``$MESHRECON_REAL``)."""
    ap.add_argument("--root", default=os.environ.get("MESHRECON_REAL", REAL_ROOT),
                    help="folder with cases.json (default ../shared/real beside the checkout, or $MESHRECON_REAL)")


def best_of(fn, repeat: int):
    """Run ``fn()`` ``repeat`` times; return the fastest wall time in seconds and the last result."""
    best, out = float("inf"), None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out
