"""QC pages: ``report.html`` of a fit or a cycle folder, ``index.html`` of a batch (Jinja2 templates).

Every page opens from disk with no network. A fit or cycle page embeds its pictures (``data:``
URIs) and, by default, plotly.js itself (about 4.6 MB), so the folder can be moved or mailed; the
fits of a batch share one ``plotly.min.js`` at the batch's top (``plotly_js="../../plotly.min.js"``)
so a cohort does not hold a copy per subject. The 3-D view is a plotly ``Mesh3d`` coloured by the
template's regions. Pages are built from what is on disk (``report.json``, the meshes, the inputs
the report names), so ``meshrecon report DIR`` rebuilds any of them; :func:`write_fit_page` takes
the in-memory label volumes too, to save reading them again right after a fit.
"""

from __future__ import annotations

import json
import os

import numpy as np

from .figures import data_uri, slice_panels

__all__ = ["write_fit_page", "write_cycle_page", "write_batch_index", "page_kind", "write_page", "ensure_plotly",
           "PLOTLY_FILE"]

PLOTLY_FILE = "plotly.min.js"
#: Region colours of the 3-D view: endocardium, epicardium, base (the template's regions 0, 1, 2).
REGION_COLOURS = ("#c0392b", "#2980b9", "#f1c40f")
REGION_NAMES = ("endocardium", "epicardium", "base")


def _environment():
    import jinja2

    return jinja2.Environment(loader=jinja2.FileSystemLoader(os.path.join(os.path.dirname(__file__), "templates")),
                              autoescape=jinja2.select_autoescape(["html", "j2"]), undefined=jinja2.StrictUndefined,
                              trim_blocks=True, lstrip_blocks=True)


def _render(template: str, path: str, **context) -> str:
    from ..io.atomic import atomic_path

    text = _environment().get_template(template).render(**context)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    return path


def _plotly_script(plotly_js: str) -> dict:
    """``{"inline": js}`` or ``{"src": relative path}`` for the page's ``<script>``."""
    if plotly_js == "inline":
        from plotly.offline import get_plotlyjs

        return {"inline": get_plotlyjs(), "src": None}
    return {"inline": None, "src": plotly_js}


def _mesh_json(V, F, regions=None) -> str:
    """A plotly figure (JSON) of the mesh, coloured by its regions when given."""
    import plotly.graph_objects as go

    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    kw = {"color": "#c0392b"}
    if regions is not None:
        from ..lv.clinical import face_regions_from_vertices

        r = np.clip(face_regions_from_vertices(F, np.asarray(regions, np.int64)), 0, len(REGION_COLOURS) - 1)
        n = len(REGION_COLOURS)
        scale = []
        for k, c in enumerate(REGION_COLOURS):  # one flat band per region: categorical, not a ramp
            scale += [[k / n, c], [(k + 1) / n, c]]
        # per face (a vertex-wise colour would blend the one-face-wide basal rim away)
        kw = {"intensity": (r + 0.5) / n, "intensitymode": "cell", "colorscale": scale, "cmin": 0.0, "cmax": 1.0,
              "showscale": False}
    fig = go.Figure(go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2], flatshading=False,
                              lighting={"ambient": 0.5, "diffuse": 0.8}, **kw))
    scene = {"aspectmode": "data", "xaxis_title": "x (mm)", "yaxis_title": "y (mm)", "zaxis_title": "z (mm)"}
    if regions is not None and np.any(np.asarray(regions) == 2):
        # look at the wall from the side, the base up and a little towards the viewer (the default camera
        # often shows the apex end on)
        up = V[np.asarray(regions) == 2].mean(axis=0) - V.mean(axis=0)
        up /= np.linalg.norm(up)
        side = np.cross(up, [0.0, 0.0, 1.0] if abs(up[2]) < 0.9 else [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        eye = 1.9 * side + 0.9 * up
        scene["camera"] = {"up": dict(zip("xyz", up.tolist())), "eye": dict(zip("xyz", eye.tolist()))}
    fig.update_layout(scene=scene, margin={"l": 0, "r": 0, "t": 0, "b": 0}, height=420)
    return fig.to_json()


def _read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


def _shifts_of(report, volumes) -> dict:
    """``{(input index, slice): world shift}`` from a report's shift rows (inputs matched by name)."""
    rows = (report.get("shifts") or {}).get("slices", [])
    index = {v.name: i for i, v in enumerate(volumes)}
    return {(index[r["input"]], int(r["slice"])): np.asarray(r["shift_world_mm"], float)
            for r in rows if r.get("shifted") and r.get("input") in index}


def _volumes_of(report, notes):
    from ..io.volumes import read_label_volumes

    paths = [p for p in report.get("inputs", []) if isinstance(p, str)]
    missing = [p for p in paths if not os.path.isfile(p)]
    if missing or not paths:
        notes.append("the inputs " + ", ".join(missing or ["(none recorded)"]) + " are not on disk: no overlays")
        return []
    return read_label_volumes(paths)


def _convergence_traces(stages) -> list:
    """The objective per evaluation, one plotly line per stage (drawn by the browser, log scale)."""
    traces, start = [], 0
    for st in stages:
        h = [float(v) for v in (st.get("history") or [])]
        if h:
            traces.append({"type": "scatter", "mode": "lines", "name": f"{st['name']} ({st['n_evals']})",
                           "x": list(range(start, start + len(h))), "y": h})
        start += len(h)
    return traces


def write_fit_page(folder: str, volumes=None, plotly_js: str = "inline", name: str = "report.html",
                   title: str | None = None, report: dict | None = None) -> str:
    """``report.html`` of a fit folder (``report.json``, ``mesh.ply``).

    ``report``: the fit's report (default: the folder's ``report.json``; a biventricular fit gives its
    LV's, with ``rv``: the RV cavity's ``cavity_ml`` and ``dice``).

    The overlays (every input slice cropped to the heart, a scale bar, before/after the slice shifts),
    the 3-D mesh, Dice per input and per slice, volumes, quality, the stages and their convergence,
    the warnings, options and versions.
    """
    from ..evaluation.metrics import slice_dices
    from ..io.meshes import read_mesh

    report = _read_json(os.path.join(folder, "report.json")) if report is None else report
    mesh = read_mesh(os.path.join(folder, "mesh.ply"))
    notes = []
    if volumes is None:
        volumes = _volumes_of(report, notes)
    myo = (report.get("options") or {}).get("myo")
    panels, per_slice = [], []
    if volumes:
        panels = [dict(p, src=data_uri(p.pop("png"))) for p in slice_panels(mesh.V, mesh.F, volumes,
                                                                            _shifts_of(report, volumes))]
        if myo is not None:
            per_slice = slice_dices(mesh.V, mesh.F, volumes, int(myo))
    stages = [{k: st.get(k) for k in ("name", "modes", "points", "n_evals", "loss_start", "loss_end", "converged",
                                      "seconds", "message")} for st in report.get("stages", [])]
    title = title or f"meshrecon fit: {os.path.basename(os.path.abspath(folder))}"
    return _render("fit.html.j2", os.path.join(folder, name), title=title,
                   report=report, warnings=list(report.get("warnings", [])) + notes, panels=panels, per_slice=per_slice,
                   stages=stages, convergence=json.dumps(_convergence_traces(report.get("stages", []))),
                   mesh_json=_mesh_json(mesh.V, mesh.F, mesh.vertex_attributes.get("region")),
                   plotly=_plotly_script(plotly_js), pretty=lambda d: json.dumps(d, indent=1, default=str),
                   shifts=(report.get("shifts") or {}).get("slices", []))


def write_cycle_page(folder: str, plotly_js: str = "inline", name: str = "report.html", title: str | None = None) -> str:
    """``report.html`` of a ``meshrecon cycle`` folder: the clinical numbers, the volume and strain
    curves, the bull's-eye, the animation, every frame's row, the 3-D ED mesh."""
    from ..io.meshes import read_mesh

    report = _read_json(os.path.join(folder, "report.json"))
    ed = report["ed_frame"]
    mesh = read_mesh(os.path.join(folder, "frames", f"mesh_{ed:03d}.ply"))
    pictures = {}
    for key, f in (("curves", "curves.png"), ("bullseye", "bullseye.png")):
        if os.path.isfile(os.path.join(folder, f)):
            with open(os.path.join(folder, f), "rb") as fh:
                pictures[key] = data_uri(fh.read())
    warnings = [n for n in report.get("notes", []) if "warning" in n.lower() or "budget" in n.lower()]
    if report.get("self_intersecting_frames"):
        warnings.append("the fitted surface intersects itself in frame(s) "
                        + ", ".join(map(str, report["self_intersecting_frames"])))
    return _render("cycle.html.j2", os.path.join(folder, name),
                   title=title or f"meshrecon cycle: {os.path.basename(os.path.abspath(folder))}", report=report,
                   warnings=warnings, pictures=pictures,
                   animation="animation.gif" if os.path.isfile(os.path.join(folder, "animation.gif")) else None,
                   mesh_json=_mesh_json(mesh.V, mesh.F, mesh.vertex_attributes.get("region")),
                   plotly=_plotly_script(plotly_js))


#: Columns of the batch index, in order: (summary column, header, decimals).
INDEX_COLUMNS = (("ef_pct", "EF %", 1), ("edv_ml", "EDV ml", 1), ("esv_ml", "ESV ml", 1), ("lv_mass_g", "mass g", 1),
                 ("dice_ed", "Dice ED", 3), ("dice_es", "Dice ES", 3), ("gar", "GAR", 3), ("seconds", "seconds", 1))


def _cell(v, decimals):
    from .qc import finite_number

    x = finite_number(v)
    return None if x is None else round(x, decimals)


def write_batch_index(out_dir: str, table=None, name: str = "index.html") -> str:
    """``index.html`` of a batch folder: one row per subject (sortable, filterable), its QC flags and
    their reasons, a thumbnail linking to the subject's ED report, and the distributions and QC
    scatter (plotly, from ``plotly.min.js`` beside the page)."""
    import pandas as pd

    from .qc import MAX_SHIFT_MM, MIN_DICE, MIN_GAR, RANGES, phase_facts, qc_flags

    if table is None:
        table = pd.read_csv(os.path.join(out_dir, "summary.csv"))
    rows = []
    for rec in table.to_dict("records"):
        s = str(rec["subject"])
        phases = {p: phase_facts(os.path.join(out_dir, s, p)) for p in ("ed", "es")}
        flags = qc_flags(rec, phases)
        link = {p: (f"{s}/{p}/report.html" if os.path.isfile(os.path.join(out_dir, s, p, "report.html")) else None)
                for p in ("ed", "es")}
        thumb = f"{s}/thumb.png" if os.path.isfile(os.path.join(out_dir, s, "thumb.png")) else None
        rows.append({"subject": s, "status": str(rec.get("status")), "reason": "" if pd.isna(rec.get("reason")) else
                     str(rec.get("reason") or ""), "flags": flags, "links": link, "thumb": thumb,
                     "cells": [_cell(rec.get(c), d) for c, _, d in INDEX_COLUMNS],
                     "warnings": sum(len(f.get("warnings", [])) for f in phases.values())})
    ensure_plotly(out_dir)
    ok = [r for r in rows if r["status"] == "ok"]
    col = {c: i for i, (c, _, _) in enumerate(INDEX_COLUMNS)}
    series = {c: [r["cells"][col[c]] for r in ok if r["cells"][col[c]] is not None] for c in ("ef_pct", "edv_ml",
                                                                                                    "lv_mass_g")}
    scatter = {"x": [r["cells"][col["dice_ed"]] for r in ok], "y": [r["cells"][col["ef_pct"]] for r in ok],
               "text": [r["subject"] for r in ok], "flagged": [bool(r["flags"]) for r in ok]}
    rules = [f"Dice on the labelled points (ED or ES) below {MIN_DICE:g}", "a stage stopped at its budget",
             *[f"{k.split('_')[0].upper() if k != 'lv_mass_g' else 'LV mass'} outside {lo:g}-{hi:g}"
               for k, (lo, hi) in RANGES.items()], f"GAR below {MIN_GAR:g}",
             f"a slice shift above {MAX_SHIFT_MM:g} mm", "failed"]
    return _render("batch.html.j2", os.path.join(out_dir, name), title=f"meshrecon batch: {os.path.basename(os.path.abspath(out_dir))}",
                   rows=rows, headers=[h for _, h, _ in INDEX_COLUMNS], n_flagged=sum(bool(r["flags"]) for r in rows),
                   n_failed=sum(r["status"] != "ok" for r in rows), series=json.dumps(series),
                   scatter=json.dumps(scatter), rules=rules, plotly_src=PLOTLY_FILE)


def ensure_plotly(out_dir: str) -> str:
    """``plotly.min.js`` at the top of a batch folder (once), for its pages."""
    from plotly.offline import get_plotlyjs

    from ..io.atomic import atomic_path

    path = os.path.join(out_dir, PLOTLY_FILE)
    if not os.path.isfile(path):
        with atomic_path(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(get_plotlyjs())
    return path


def page_kind(folder: str) -> str:
    """``"fit"``, ``"cycle"`` or ``"batch"`` by what ``folder`` holds (a ValueError naming it otherwise)."""
    has = lambda f: os.path.isfile(os.path.join(folder, f))  # noqa: E731
    if has("cycle.npz") and has("report.json"):
        return "cycle"
    if has("mesh.ply") and has("report.json"):
        return "fit"
    if has("summary.csv"):
        return "batch"
    found = ", ".join(sorted(os.listdir(folder)))[:200] or "nothing"
    raise ValueError(f"{folder}: expected a fit folder (mesh.ply, report.json), a cycle folder (cycle.npz, "
                     f"report.json) or a batch folder (summary.csv); found {found}")


def write_page(folder: str) -> str:
    """Rebuild the page of ``folder`` (:func:`page_kind`); return its path."""
    kind = page_kind(folder)
    if kind == "fit":
        # a batch's fit (DIR/<subject>/ed) uses the batch's plotly.min.js when it is there
        top = os.path.join(folder, os.pardir, os.pardir, PLOTLY_FILE)
        return write_fit_page(folder, plotly_js="../../" + PLOTLY_FILE if os.path.isfile(top) else "inline")
    if kind == "cycle":
        return write_cycle_page(folder)
    return write_batch_index(folder)
