"""Cohort manifests: one row per subject, read from CSV (pandas) and checked once.

Columns (``subject`` and ``ed_sax`` are required):

* ``subject``: identifier, also the name of the subject's output folder;
* ``ed_sax``, ``es_sax``: the short-axis label files of each phase;
* ``ed_lax``, ``es_lax``: long-axis label files of each phase, ``;``-separated (optional);
* ``sax_4d``: a 4-D short-axis label file (the cardiac-cycle mode; optional);
* ``preset`` (``acdc``, ``ukbb``, ``mmwhs``) or ``myo``, ``cavity``, ``rv`` label values;
* ``options``: per-subject :class:`~meshrecon.fitting.FitOptions` fields as JSON, e.g.
  ``{"faces": 800}`` (optional).

Relative file paths are relative to the manifest's folder.
"""

from __future__ import annotations

import json
import os

from ..fitting.options import PRESETS, option_fields

__all__ = ["MANIFEST_COLUMNS", "RESERVED_NAMES", "read_manifest", "write_manifest", "subject_options", "subject_files"]

MANIFEST_COLUMNS = ("subject", "ed_sax", "es_sax", "ed_lax", "es_lax", "sax_4d", "preset", "myo", "cavity", "rv",
                    "options")
#: What a batch writes in its output folder itself: no subject may be called so (any case).
RESERVED_NAMES = ("summary.csv", "summary.parquet", "summary.png", "index.html", "plotly.min.js")
#: What a manifest row's ``options`` may set: every option of the schema but the labels (columns), the
#: progress bars and the stages (Python objects).
_FIT_FIELDS = {f.name for f in option_fields()} - {"myo", "cavity", "rv", "progress", "stages"}


def _blank(v) -> bool:
    return v is None or (isinstance(v, float) and v != v) or (isinstance(v, str) and not v.strip())


def read_manifest(manifest):
    """A manifest as a pandas DataFrame, validated: ``manifest`` is a CSV path or a DataFrame.

    Raises
    ------
    ValueError
        Naming the row (subject) and column of the first problem found.
    """
    import pandas as pd

    base = ""
    if isinstance(manifest, (str, os.PathLike)):
        path = os.fspath(manifest)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"{path}: no such manifest file")
        try:
            df = pd.read_csv(path, dtype=str, keep_default_na=False)
        except Exception as exc:  # pandas raises several parser errors
            raise ValueError(f"{path}: not a readable CSV manifest ({type(exc).__name__}: {exc})") from exc
        base = os.path.dirname(os.path.abspath(path))
    elif isinstance(manifest, pd.DataFrame):
        df = manifest.astype(object).where(manifest.notna(), "").astype(str)
    else:
        raise TypeError(f"manifest: expected a CSV path or a pandas DataFrame, got {type(manifest).__name__}")
    unknown = [c for c in df.columns if c not in MANIFEST_COLUMNS]
    if unknown:
        raise ValueError(f"manifest: unknown column(s) {unknown}; expected some of {', '.join(MANIFEST_COLUMNS)}")
    for col in ("subject", "ed_sax"):
        if col not in df.columns:
            raise ValueError(f"manifest: the column {col!r} is required")
    for col in MANIFEST_COLUMNS:
        if col not in df.columns:
            df[col] = ""
    if df.empty:
        raise ValueError("manifest: has no subjects")
    df = df.apply(lambda col: col.str.strip())  # " A " is subject "A": strip before any check
    dup = df["subject"][df["subject"].duplicated()].tolist()
    if dup:
        raise ValueError(f"manifest: subject(s) listed twice (after removing surrounding spaces): {sorted(set(dup))}")
    for _, row in df.iterrows():
        s = row["subject"]
        if not s or s.startswith(".") or os.sep in s or (os.altsep and os.altsep in s):
            raise ValueError(f"manifest: subject {s!r} is not usable as a folder name")
        if s.lower() in RESERVED_NAMES:
            raise ValueError(f"manifest: subject {s!r} has the name of a file the batch writes itself "
                             f"({', '.join(RESERVED_NAMES)}); rename the subject")
        if _blank(row["preset"]) and _blank(row["myo"]):
            raise ValueError(f"manifest: subject {s}: give a preset ({', '.join(PRESETS)}) or a myo label value")
        if not _blank(row["preset"]) and row["preset"] not in PRESETS:
            raise ValueError(f"manifest: subject {s}: preset {row['preset']!r}; expected one of {', '.join(PRESETS)}")
        subject_options(row)  # the labels and the per-subject options parse
    for col in ("ed_sax", "es_sax", "ed_lax", "es_lax", "sax_4d"):
        df[col] = [";".join(_resolve(p, base) for p in str(v).split(";") if p.strip()) for v in df[col]]
    return df.reset_index(drop=True)


def _resolve(p: str, base: str) -> str:
    p = p.strip()
    return p if os.path.isabs(p) or not base else os.path.normpath(os.path.join(base, p))


def subject_options(row) -> dict:
    """``FitOptions`` keyword arguments of a manifest row (labels from the preset or the columns)."""
    s = row["subject"]
    myo, cavity, rv = PRESETS[row["preset"]] if not _blank(row["preset"]) else (None, None, None)
    vals = {}
    for name, default in (("myo", myo), ("cavity", cavity), ("rv", rv)):
        v = row[name]
        if _blank(v):
            vals[name] = default
        else:
            try:
                vals[name] = int(str(v))
            except ValueError:
                raise ValueError(f"manifest: subject {s}: {name} must be an integer label value, got {v!r}") from None
    extra = {}
    if not _blank(row["options"]):
        try:
            extra = json.loads(row["options"])
        except json.JSONDecodeError as exc:
            raise ValueError(f"manifest: subject {s}: options are not JSON ({exc})") from None
        if not isinstance(extra, dict) or set(extra) - _FIT_FIELDS:
            bad = sorted(set(extra) - _FIT_FIELDS) if isinstance(extra, dict) else extra
            raise ValueError(f"manifest: subject {s}: unknown option(s) {bad}; known: {', '.join(sorted(_FIT_FIELDS))}")
    return {**vals, **extra}


def subject_files(row, phase: str) -> list:
    """The label files of one phase (``"ed"`` or ``"es"``): short axis first, then long axis."""
    files = [p for p in str(row[f"{phase}_sax"]).split(";") if p]
    return files + [p for p in str(row[f"{phase}_lax"]).split(";") if p]


def write_manifest(df, path, force: bool = False) -> str:
    """Write a manifest DataFrame as CSV, atomically, its file paths relative to the manifest.

    Paths in ``df`` are absolute or relative to the current folder (as :func:`scan_folder`
    returns them); they are written relative to the manifest's own folder, which is how
    :func:`read_manifest` reads them, wherever either is run from.
    """
    from ..io.atomic import atomic_path

    path = os.fspath(path)
    base = os.path.dirname(os.path.abspath(path))
    df = df.copy()
    for col in ("ed_sax", "es_sax", "ed_lax", "es_lax", "sax_4d"):
        if col in df.columns:
            df[col] = [";".join(os.path.relpath(os.path.abspath(p.strip()), base) for p in str(v).split(";")
                                if p.strip()) for v in df[col].fillna("")]
    with atomic_path(path, force=force) as tmp:
        df.to_csv(tmp, index=False)
    return path
