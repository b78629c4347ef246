"""A fit's outputs: the report, and the folder of files (mesh, report, parameters, overlay, QC page), all or nothing.

Everything goes into a temporary folder next to the target first; only when every file
is written is it renamed into place, so an error or Ctrl-C leaves no half-written output.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..io.atomic import json_safe, output_folder, write_report
from ..io.meshes import write_mesh

__all__ = ["write_fit_outputs", "fit_report"]


def _write_corrected(volumes, shifts: dict, folder: str) -> list:
    """Each input with its slices moved back by their shifts (nearest neighbour), as NIfTI in ``folder``."""
    from ..fitting.misregistration import shift_slices
    from ..io.volumes import write_labels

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
    from .base import base_summary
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
        report = json_safe(fit_report(result))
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
        shifts = result.slice_shifts()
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
