"""One subject of a cohort: both phases fitted, the clinical numbers, a summary row; all or nothing.

``DIR/<subject>/`` receives ``ed/`` and ``es/`` (each the outputs of ``meshrecon fit``),
``clinical.json`` and, written last, ``done.json`` (the completion marker, holding the
summary row, the inputs it was made from, and the size and SHA-256 of every file written).
Everything is written in a hidden temporary folder next to it (``.<subject>.XXXXXXXX.meshrecon-tmp``,
the random part always eight characters, so the subject a temporary folder belongs to is read
back exactly) and renamed into place, so a subject folder either is complete or does not
exist. A subject is complete when its ``done.json`` matches its manifest row and every file
it lists is there, unchanged.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
import time

import numpy as np

__all__ = ["SUMMARY_COLUMNS", "process_subject", "completed_row", "row_signature",
           "temporaries", "output_checksums"]

SUMMARY_COLUMNS = ("subject", "status", "reason", "edv_ml", "esv_ml", "sv_ml", "ef_pct", "lv_mass_g", "gls_pct",
                   "gcs_pct", "rvedv_ml", "rvesv_ml", "rvef_pct", "dice_ed", "dice_es", "gar", "seconds")
DONE = "done.json"
TEMP_SUFFIX = ".meshrecon-tmp"
_TEMP = re.compile(r"^\.(?P<subject>.+)\.[a-z0-9_]{8}" + re.escape(TEMP_SUFFIX) + r"(\.old)?$")
#: One thread per worker for every library that would start its own: meshrecon's kernels,
#: libigl's parallel loops (AABB queries, winding numbers), OpenMP and BLAS. Workers then
#: do not oversubscribe the cores, and N workers give about N times the throughput.
SINGLE_THREAD_ENV = {"MESHRECON_THREADS": "1", "IGL_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
                     "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def row_signature(row: dict) -> dict:
    """What a subject's result depends on: its manifest row and the files' sizes and times."""
    files = {}
    for col in ("ed_sax", "es_sax", "ed_lax", "es_lax", "sax_4d"):
        for p in str(row.get(col, "")).split(";"):
            if p:
                try:
                    st = os.stat(p)
                    files[p] = [st.st_size, int(st.st_mtime)]
                except OSError:
                    files[p] = None
    return {"row": {k: str(v) for k, v in row.items()}, "files": files}


def output_checksums(folder: str) -> dict:
    """``{relative path: [size, sha256]}`` of every file under ``folder`` (``done.json`` aside)."""
    sums = {}
    for root, dirs, files in os.walk(folder):
        dirs.sort()
        for f in sorted(files):
            p = os.path.join(root, f)
            rel = os.path.relpath(p, folder).replace(os.sep, "/")
            if rel == DONE:
                continue
            h = hashlib.sha256()
            with open(p, "rb") as fh:
                for chunk in iter(lambda: fh.read(1 << 20), b""):
                    h.update(chunk)
            sums[rel] = [os.path.getsize(p), h.hexdigest()]
    return sums


def completed_row(out_dir: str, row: dict, why: list | None = None):
    """The summary row of a subject already done with these inputs and intact outputs, or None.

    Parameters
    ----------
    why : list, optional
        Receives one line when a ``done.json`` exists but the subject must be recomputed (its
        inputs changed, a listed output is missing or altered).
    """
    subject = str(row["subject"])
    path = os.path.join(out_dir, subject, DONE)
    if not os.path.lexists(path):
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            done = json.load(fh)
        if not isinstance(done, dict):
            raise ValueError("not a JSON object")
    except (OSError, ValueError) as exc:
        return _stale(why, f"{subject}: {DONE} is unreadable ({exc}); recomputing")
    if done.get("signature") != row_signature(row):
        return _stale(why, f"{subject}: its manifest row or input files changed since it was done; recomputing")
    listed = done.get("outputs")
    if not isinstance(listed, dict) or not listed:
        return _stale(why, f"{subject}: {DONE} lists no outputs (an older meshrecon wrote it); recomputing")
    have = output_checksums(os.path.join(out_dir, subject))
    for rel, sig in listed.items():
        if rel not in have:
            return _stale(why, f"{subject}: {rel} is missing; recomputing")
        if have[rel] != sig:
            return _stale(why, f"{subject}: {rel} has changed since it was written; recomputing")
    return done.get("summary")


def _stale(why, line):
    if why is not None:
        why.append(line)
    return None


def temporaries(out_dir: str, subjects) -> list:
    """The hidden temporary folders in ``out_dir`` that belong to exactly these subjects."""
    subjects = set(map(str, subjects))
    found = []
    for name in os.listdir(out_dir):
        m = _TEMP.match(name)
        if m and m.group("subject") in subjects and os.path.isdir(os.path.join(out_dir, name)):
            found.append(os.path.join(out_dir, name))
    return found


def _failed(subject, reason, seconds):
    return {"subject": subject, "status": "failed", "reason": " ".join(str(reason).split()),
            **{k: None for k in SUMMARY_COLUMNS[3:-1]}, "seconds": round(seconds, 2)}


def _clear_leftovers(out_dir: str, subject: str) -> None:
    """Remove the hidden temporary folders a killed worker left for this subject (only its own)."""
    for p in temporaries(out_dir, [subject]):
        shutil.rmtree(p, ignore_errors=True)


def process_subject(row: dict, out_dir: str, mode: str = "edes") -> dict:
    """Fit one subject and write ``DIR/<subject>/`` atomically; return its summary row.

    Any failure (unreadable file, missing label, a fit that does not converge) becomes a
    row with ``status="failed"`` and a one-line ``reason``; nothing is written for it.
    The thread settings of :data:`SINGLE_THREAD_ENV` hold while it runs (also on clusters
    not started by ``run_batch``, before libigl first runs) and are put back after: run in a
    caller's own process it must not leave that process, and every program it starts later,
    single-threaded (BLAS reads them when it loads, and its thread count changes rounding).
    """
    saved = {k: os.environ.get(k) for k in SINGLE_THREAD_ENV}
    os.environ.update(SINGLE_THREAD_ENV)
    try:
        return _process_subject(row, out_dir, mode)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _process_subject(row: dict, out_dir: str, mode: str) -> dict:
    from .. import __version__
    from ..fitting import FitOptions, fit_labels
    from ..io.atomic import replace_path
    from ..outputs.fit import write_fit_outputs
    from ..io.volumes import read_label_volumes
    from ..lv.clinical import clinical_measures
    from ..report.figures import thumbnail
    from ..report.pages import PLOTLY_FILE
    from .manifest import subject_files, subject_options

    subject = str(row["subject"])
    t0 = time.perf_counter()
    if mode != "edes":
        return _failed(subject, f"mode {mode!r} is not available; use 'edes'", 0.0)
    _clear_leftovers(out_dir, subject)
    tmp = tempfile.mkdtemp(prefix=f".{subject}.", suffix=TEMP_SUFFIX, dir=out_dir)
    try:
        options = FitOptions(**subject_options(row))
        biv = options.template == "biv"  # the options column's {"template": "biv"}: both ventricles
        fits, dice = {}, {}
        for phase in ("ed", "es"):
            files = subject_files(row, phase)
            if not files:
                raise ValueError(f"no {phase.upper()} label files")
            vols = read_label_volumes(files)
            title = f"meshrecon fit: {subject} {phase.upper()}"
            if biv:
                from ..biv import fit_biv
                from ..outputs.biv import write_biv_outputs

                r = fit_biv(vols, options)
                rep = write_biv_outputs(r, vols, os.path.join(tmp, phase), page="../../" + PLOTLY_FILE,
                                        page_title=title)
                lv, lv_rep = r.lv, rep["lv"]
            else:
                r = lv = fit_labels(vols, options)
                rep = lv_rep = write_fit_outputs(r, vols, os.path.join(tmp, phase), page="../../" + PLOTLY_FILE,
                                                 page_title=title)
            if not lv_rep["converged"]:
                raise RuntimeError(f"{phase.upper()} fit did not converge (optimizer code {lv_rep['optimizer_code']})")
            fits[phase], dice[phase] = (r, lv_rep), lv_rep["dice"]["overall"]
            if phase == "ed":  # the batch index's picture of the subject
                with open(os.path.join(tmp, "thumb.png"), "wb") as fh:
                    fh.write(thumbnail(lv.V, lv.F, vols))
        (ed, rep_ed), (es, _) = fits["ed"], fits["es"]
        rv = {}
        if biv:
            from ..biv.function import rv_function

            rv = rv_function([(ed.rv.V, ed.rv.F), (es.rv.V, es.rv.F)], ed.template.rv, ed=0, es=1)
            rv = {k: rv[k] for k in ("rvedv_ml", "rvesv_ml", "rvsv_ml", "rvef_pct", "rv_gls_pct")}
            ed, es = ed.lv, es.lv
        t = ed.template
        frames = (t.frames, t.V) if t.frames is not None else (None, None)
        m = {**clinical_measures(ed.V, es.V, t.F, t.vertex_regions, *frames), **rv}
        with open(os.path.join(tmp, "clinical.json"), "w", encoding="utf-8") as fh:
            json.dump(m, fh, indent=2)
        summary = {"subject": subject, "status": "ok", "reason": "", "edv_ml": m["edv_ml"], "esv_ml": m["esv_ml"],
                   "sv_ml": m["sv_ml"], "ef_pct": m["ef_pct"], "lv_mass_g": m["lv_mass_ed_g"],
                   "gls_pct": m.get("gls_pct"), "gcs_pct": m.get("gcs_pct"), "rvedv_ml": m.get("rvedv_ml"),
                   "rvesv_ml": m.get("rvesv_ml"), "rvef_pct": m.get("rvef_pct"), "dice_ed": dice["ed"],
                   "dice_es": dice["es"], "gar": rep_ed["gar"], "seconds": round(time.perf_counter() - t0, 2),
                   "meshrecon": __version__, "numpy": np.__version__}
        summary = {k: (round(v, 4) if isinstance(v, float) else v) for k, v in summary.items()}
        with open(os.path.join(tmp, DONE), "w", encoding="utf-8") as fh:  # the completion marker, last
            json.dump({"summary": summary, "signature": row_signature(row), "outputs": output_checksums(tmp)}, fh,
                      indent=2)
        os.chmod(tmp, 0o755)
        replace_path(tmp, os.path.join(out_dir, subject))
        return summary
    except Exception as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        return _failed(subject, f"{type(exc).__name__}: {exc}" if not isinstance(exc, (ValueError, OSError, RuntimeError))
                       else str(exc), time.perf_counter() - t0)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
