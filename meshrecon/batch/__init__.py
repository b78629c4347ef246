"""Cohorts: manifests (CSV), folder scans of public layouts, and batch runs on Dask.

``meshrecon batch scan DIR --layout acdc|ukbb --out MANIFEST.csv`` and
``meshrecon batch run MANIFEST --out DIR [--workers N] [--scheduler ADDRESS]``; from
Python, :func:`run_batch` with a manifest path or DataFrame and, optionally, a client.
"""

from .manifest import MANIFEST_COLUMNS, read_manifest, write_manifest
from .run import BatchResult, run_batch, summary_figure
from .scan import LAYOUTS, scan_folder
from .subject import SUMMARY_COLUMNS, process_subject

__all__ = ["MANIFEST_COLUMNS", "read_manifest", "write_manifest", "BatchResult", "run_batch", "summary_figure",
           "LAYOUTS", "scan_folder", "SUMMARY_COLUMNS", "process_subject"]
