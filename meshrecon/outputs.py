"""Writing a fit's outputs: mesh, report, parameters and overlay, all or nothing.

Everything goes into a temporary folder next to the target first; only when every file
is written is it renamed into place, so an error or Ctrl-C leaves no half-written output.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile

import numpy as np

from .io.atomic import check_output
from .io.meshes import write_mesh

__all__ = ["write_fit_outputs", "json_safe", "replace_path"]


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
                      render: bool = False) -> dict:
    """Write ``mesh.ply``, ``report.json``, ``params.npz`` and ``overlay.png`` to ``out_dir``.

    With ``render``, also ``render.png``: two views of the mesh drawn off-screen by Open3D
    (:func:`meshrecon.viz.render_offscreen`); where Open3D cannot render, the same views
    drawn by matplotlib, and ``report["outputs"]["render_note"]`` says why.

    Returns the report (as written).
    """
    out_dir = check_output(out_dir, kind="folder", force=force)
    parent = os.path.dirname(out_dir)
    tmp = tempfile.mkdtemp(prefix=f".{os.path.basename(out_dir)}.", dir=parent)
    try:
        t = result.template
        attrs = {"region": t.vertex_regions} if t.vertex_regions is not None else None
        write_mesh(os.path.join(tmp, "mesh.ply"), result.V, result.F, attrs)
        report = json_safe(result.report())
        report["outputs"] = {"mesh": "mesh.ply", "report": "report.json", "params": "params.npz"}
        p = result.params
        np.savez(
            os.path.join(tmp, "params.npz"),
            q=p.q, s=p.s, t=p.t, phi=p.phi,
            basis_id=result.basis.basis_id if result.basis is not None else "",
            template=t.name, faces=t.n_faces, model=result.options.model,
        )
        if overlay:
            from .viz.overlay import slice_overlay

            d = report["dice"]["overall"]
            slice_overlay(result.V, result.F, volumes, os.path.join(tmp, "overlay.png"),
                          title=f"meshrecon fit: Dice {d:.3f} on the labelled points, GAR {report['gar']:.3f}")
            report["outputs"]["overlay"] = "overlay.png"
        if render:
            from .viz.offscreen import render_png

            how = render_png(result.V, result.F, os.path.join(tmp, "render.png"))
            report["outputs"].update({"render": "render.png", "render_backend": how["backend"]})
            if "note" in how:
                report["outputs"]["render_note"] = how["note"]
        with open(os.path.join(tmp, "report.json"), "w", encoding="utf-8") as fh:
            json.dump(report, fh, indent=2, allow_nan=False)
        os.chmod(tmp, 0o755)
        replace_path(tmp, out_dir)
        return report
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
