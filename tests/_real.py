"""Where the shipped real-anatomy cases are (``data_samples/real``, third-party licences beside them)."""

from pathlib import Path

REAL = Path(__file__).resolve().parent.parent / "data_samples" / "real"
