"""Manifests from folder layouts of public cohorts: ACDC and UK Biobank.

* ``acdc``: ``patientNNN/patientNNN_frameMM_gt.nii.gz`` label files and ``Info.cfg`` with
  ``ED: MM`` and ``ES: MM`` lines giving the two frames (ACDC labels: preset ``acdc``).
* ``ukbb``: ``ID/seg_sa_ED.nii.gz`` and ``ID/seg_sa_ES.nii.gz`` (plus
  ``seg_la_2ch_ED.nii.gz``-style long-axis files when present, and ``seg_sa.nii.gz``,
  the 4-D short-axis segmentation of the cycle); preset ``ukbb``.
"""

from __future__ import annotations

import os
import re

from .._validate import as_choice

__all__ = ["LAYOUTS", "scan_folder"]

LAYOUTS = ("acdc", "ukbb")


def _info_frames(path: str) -> dict:
    frames = {}
    with open(path, encoding="utf-8", errors="replace") as fh:
        for line in fh:
            m = re.match(r"\s*(ED|ES)\s*:\s*(\d+)\s*$", line)
            if m:
                frames[m.group(1)] = int(m.group(2))
    return frames


def _acdc_row(folder: str, name: str):
    info = os.path.join(folder, "Info.cfg")
    if not os.path.isfile(info):
        return None, f"{name}: no Info.cfg"
    frames = _info_frames(info)
    if set(frames) != {"ED", "ES"}:
        return None, f"{name}: Info.cfg gives no ED and ES frame numbers"
    files = {}
    for ph in ("ED", "ES"):
        f = os.path.join(folder, f"{name}_frame{frames[ph]:02d}_gt.nii.gz")
        if not os.path.isfile(f):
            return None, f"{name}: {os.path.basename(f)} (the {ph} frame of Info.cfg) is missing"
        files[ph] = f
    return {"subject": name, "ed_sax": files["ED"], "es_sax": files["ES"], "preset": "acdc"}, None


def _ukbb_row(folder: str, name: str):
    ed, es = (os.path.join(folder, f"seg_sa_{ph}.nii.gz") for ph in ("ED", "ES"))
    if not (os.path.isfile(ed) and os.path.isfile(es)):
        return None, f"{name}: no seg_sa_ED.nii.gz and seg_sa_ES.nii.gz"
    row = {"subject": name, "ed_sax": ed, "es_sax": es, "preset": "ukbb"}
    for ph in ("ED", "ES"):
        lax = sorted(f for f in os.listdir(folder) if re.fullmatch(rf"seg_la_\d+ch_{ph}\.nii\.gz", f))
        row[f"{ph.lower()}_lax"] = ";".join(os.path.join(folder, f) for f in lax)
    cycle = os.path.join(folder, "seg_sa.nii.gz")
    row["sax_4d"] = cycle if os.path.isfile(cycle) else ""
    return row, None


def scan_folder(folder, layout: str):
    """A manifest DataFrame of every subject folder in ``folder`` laid out as ``layout``.

    Returns
    -------
    manifest : pandas.DataFrame
    skipped : list of str
        One line per folder that is not a complete subject, and why.
    """
    import pandas as pd

    as_choice(layout, "layout", LAYOUTS)
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{folder}: no such folder")
    rows, skipped = [], []
    for name in sorted(os.listdir(folder)):
        sub = os.path.join(folder, name)
        if not os.path.isdir(sub) or name.startswith("."):
            continue
        if layout == "acdc" and not re.fullmatch(r"patient\d+", name):
            skipped.append(f"{name}: not a patientNNN folder")
            continue
        row, why = (_acdc_row if layout == "acdc" else _ukbb_row)(sub, name)
        if row is None:
            skipped.append(why)
        else:
            rows.append(row)
    if not rows:
        raise ValueError(f"{folder}: no subject in the {layout} layout found" + (f" ({skipped[0]}, ...)" if skipped
                                                                                   else ""))
    return pd.DataFrame(rows).fillna(""), skipped
