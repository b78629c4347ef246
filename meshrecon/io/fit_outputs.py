"""Writing a fit's outputs: mesh, report, parameters and overlay, all or nothing.

Everything goes into a temporary folder next to the target first; only when every file
is written is it renamed into place, so an error or Ctrl-C leaves no half-written output.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import tempfile

import numpy as np

from .atomic import check_output
from .meshes import write_mesh

__all__ = ["write_fit_outputs", "fit_report", "json_safe", "replace_path", "output_folder", "write_report"]


def _slice_shifts(result) -> dict:
    """``{(input index, slice index): world shift (3,)}`` of a fit's shifted slices (empty if none)."""
    if result.shifts is None:
        return {}
    return {(i, k): np.asarray(row["shift_world_mm"], float)
            for (i, _, k), row in zip(result.samples.slices, result.shifts["slices"]) if row["shifted"]}


def _write_corrected(volumes, shifts: dict, folder: str) -> list:
    """Each input with its slices moved back by their shifts (nearest neighbour), as NIfTI in ``folder``."""
    from ..fitting.misregistration import shift_slices
    from .volumes import write_labels

    names = []
    for i, vol in enumerate(volumes):
        # the slice's content sits d away from where it belongs: move it by -d
        back = {k: -d for (j, k), d in shifts.items() if j == i}
        lab = shift_slices(vol, back).labels if back else vol.labels
        base = vol.name if vol.name.endswith((".nii", ".nii.gz")) else f"{vol.name}.nii.gz"
        name = base if base not in names else f"{i}_{base}"
        write_labels(os.path.join(folder, name), lab, vol.affine, codes=vol.xform_codes)  # the input's codes
        names.append(name)
    return names


def fit_report(result) -> dict:
    """Everything a reader needs to trust (or distrust) a :class:`meshrecon.fitting.FitResult`.

    Dice on the labelled points, mesh quality (GAR, watertightness, genus and
    self-intersections), volumes, every stage's evaluations and stopping reason, the
    anatomical frame, warnings, options and versions.
    """
    import igl
    import nlopt
    import scipy

    from .. import __version__
    from ..evaluation.metrics import self_intersections
    from ..fitting.base_plane import base_summary
    from ..fitting.options import options_dict
    from ..fitting.terms import cavity_volume
    from ..geometry import enclosed_volume, good_angle_ratio
    from ..geometry.topology import mesh_report

    V, F = result.V, result.F
    r = mesh_report(V, F)
    vol = {"myocardium_ml": round(enclosed_volume(V, F) / 1000.0, 3)}
    if result.template.face_regions is not None:
        vol["cavity_ml"] = round(cavity_volume(V, result.template)[0] / 1000.0, 3)
    last = result.stages[-1] if result.stages else {}
    budget = [st["name"] for st in result.stages if st.get("code") == 5]
    rep = {
        "dice": result.dice_on_samples(),
        "gar": round(good_angle_ratio(V, F), 4),
        "mesh": {"vertices": int(V.shape[0]), "faces": int(F.shape[0]), "watertight": r.watertight,
                 "genus": r.genus, "self_intersections": self_intersections(V, F)},
        "volumes": vol,
        "stages": result.stages,
        "evaluations": int(sum(st["n_evals"] for st in result.stages)),
        "optimizer_code": last.get("code"),
        "converged": bool(last.get("converged", False)),
        "stages_at_budget": budget,
        "seconds": {"total": round(result.seconds, 3), **{st["name"]: st["seconds"] for st in result.stages}},
        "samples": result.samples.summary(),
        "frame": {"base_centre_mm": np.round(result.frame.base_centre, 3).tolist(),
                  "long_axis": np.round(result.frame.long_axis, 5).tolist(),
                  "septal": np.round(result.frame.septal, 5).tolist(), "notes": list(result.frame.notes)},
        "inputs": result.inputs,
        "warnings": list(result.warnings),
        "modes_used": int(result.basis.n_modes) if result.basis is not None else None,
        "options": options_dict(result.options),
        "versions": {"meshrecon": __version__, "numpy": np.__version__, "scipy": scipy.__version__,
                     "libigl": getattr(igl, "__version__", "unknown"), "nlopt": nlopt.__version__},
        "units": "mm, world (scanner) coordinates",
    }
    if result.shifts is not None:
        rep["shifts"] = result.shifts
    base = base_summary(result)
    if base is not None:
        rep["base"] = base
    if getattr(result, "capacity", None) is not None:
        rep["capacity"] = result.capacity.report(result.template.n_faces)
    return rep


def replace_path(tmp: str, target: str) -> None:
    """Move the finished ``tmp`` (file or folder) to ``target``, removing what was there.

    The old ``target`` (a file or a folder) is first renamed aside and deleted only after
    the new one is in place, so an interruption leaves either the old or the new output.
    """
    if not os.path.lexists(target):
        os.rename(tmp, target)
        return
    old = f"{tmp}.old"
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old, target)
        raise
    if os.path.isdir(old) and not os.path.islink(old):
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.remove(old)


def json_safe(obj, reason: str = "not a finite number"):
    """Replace NaN/inf by None (JSON has no NaN) and numpy scalars by Python ones."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_fit_outputs(result, volumes, out_dir, force: bool = False, overlay: bool = True,
                      render: bool = False, corrected: bool = False, page="inline", page_title: str | None = None) -> dict:
    """Write ``mesh.ply``, ``report.json``, ``params.npz``, ``overlay.png`` and ``report.html`` to ``out_dir``.

    ``page``: the QC page :func:`meshrecon.report.write_fit_page` (``"inline"``: plotly.js embedded,
    a relative path: the ``plotly.min.js`` it loads, e.g. a batch's; None: no page).

    With ``render``, also ``render.png``: two views of the mesh drawn off-screen by Open3D
    (:func:`meshrecon.viz.render_offscreen`); where Open3D cannot render, the same views
    drawn by matplotlib, and ``report["outputs"]["render_note"]`` says why.

    With ``corrected`` (and a fit that estimated slice shifts), also ``corrected/``: every
    input with its slices moved back by their estimated shifts (same affine, labels
    resampled nearest-neighbour), so the correction can be seen and reused.

    Returns the report (as written).
    """
    with output_folder(out_dir, force) as tmp:
        t = result.template
        attrs = {"region": t.vertex_regions} if t.vertex_regions is not None else None
        write_mesh(os.path.join(tmp, "mesh.ply"), result.V, result.F, attrs)
        report = json_safe(result.report())
        report["outputs"] = {"mesh": "mesh.ply", "report": "report.json", "params": "params.npz"}
        p = result.params
        np.savez(
            os.path.join(tmp, "params.npz"),
            q=p.q, s=p.s, t=p.t, phi=p.phi,
            base_lift=result.base_lift if result.base_lift is not None else np.zeros(0),
            basis_id=result.basis.basis_id if result.basis is not None else "",
            template=t.name, faces=t.n_faces, model=result.options.model,
            template_recipe=json.dumps(t.recipe) if t.recipe is not None else "",
        )
        shifts = _slice_shifts(result)
        if overlay:
            from ..viz.overlay import slice_overlay

            d = report["dice"]["overall"]
            slice_overlay(result.V, result.F, volumes, os.path.join(tmp, "overlay.png"), shifts=shifts,
                          title=f"meshrecon fit: Dice {d:.3f} on the labelled points, GAR {report['gar']:.3f}"
                          + (" (slices at their corrected positions)" if shifts else ""))
            report["outputs"]["overlay"] = "overlay.png"
        if corrected and shifts:
            os.mkdir(os.path.join(tmp, "corrected"))
            report["outputs"]["corrected"] = [
                os.path.join("corrected", name) for name in _write_corrected(volumes, shifts, os.path.join(tmp, "corrected"))]
        if render:
            from ..viz.offscreen import render_png

            how = render_png(result.V, result.F, os.path.join(tmp, "render.png"))
            report["outputs"].update({"render": "render.png", "render_backend": how["backend"]})
            if "note" in how:
                report["outputs"]["render_note"] = how["note"]
        if page is not None:
            report["outputs"]["page"] = "report.html"
        write_report(os.path.join(tmp, "report.json"), report)
        if page is not None:
            from ..report import write_fit_page

            write_fit_page(tmp, volumes=volumes, plotly_js=page,
                           title=page_title or f"meshrecon fit: {os.path.basename(os.path.abspath(out_dir))}")
    return report


@contextlib.contextmanager
def output_folder(out_dir, force: bool = False):
    """Build an output folder under a hidden temporary name next to ``out_dir``; when the block
    succeeds, it replaces ``out_dir`` (:func:`replace_path`), otherwise it is removed.

    ``out_dir`` is checked first (:func:`meshrecon.io.atomic.check_output`), so nothing is
    done for an output that could not be written.
    """
    out_dir = check_output(out_dir, kind="folder", force=force)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(out_dir)}.", dir=os.path.dirname(out_dir))
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        replace_path(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def write_report(path, report: dict) -> None:
    """A report as indented JSON (finite numbers only: :func:`json_safe` first)."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2, allow_nan=False)
