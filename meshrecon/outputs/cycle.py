"""What ``meshrecon cycle`` writes: per-frame meshes, the whole sequence, curves, report, animation.

``OUT/``
    ``frames/mesh_000.ply ...`` (one per fitted frame, one connectivity, world mm, with the
    template's vertex regions); ``cycle.npz`` (``vertices`` ``(T, n, 3)``, ``faces``, the
    input frame indices and every frame's GHD parameters); ``curves.csv`` and
    ``curves.png`` (volumes and strains per frame); ``bullseye.png`` (AHA 17-segment wall
    thickening from ED to ES; every segment's numbers under ``aha`` in ``report.json``);
    ``report.json``; ``animation.gif`` (the mesh over the cycle); ``report.html`` (the QC page,
    :func:`meshrecon.report.write_cycle_page`).

The folder is written under a hidden temporary name and renamed when complete, so an
interruption leaves either the old output or nothing.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..io.atomic import json_safe, output_folder, write_report
from ..io.meshes import write_mesh
from .fit import fit_report

__all__ = ["cycle_report", "write_cycle_outputs", "curves_table", "curves_plot", "cycle_animation", "CURVE_COLUMNS", "RV_CURVE_COLUMNS"]

CURVE_COLUMNS = ("frame", "time_ms", "cavity_ml", "myocardium_ml", "gls_endo_pct", "gcs_endo_pct", "gls_mid_pct",
                 "gcs_mid_pct", "dice", "evaluations", "seconds")


#: The RV's curves, in a biventricular cycle's report (:class:`meshrecon.biv.cycle.BivCycleResult`).
RV_CURVE_COLUMNS = ("rv_ml", "rv_gls_pct")


def curves_table(report: dict):
    """The per-frame curves of a cycle report as a pandas DataFrame (the ``curves.csv`` columns, and the
    RV's of a biventricular cycle)."""
    import pandas as pd

    cols = CURVE_COLUMNS + (RV_CURVE_COLUMNS if "rv" in report else ())
    return pd.DataFrame([{k: row.get(k) for k in cols} for row in report["frames"]], columns=cols)


def curves_plot(report: dict, path, dpi: int = 90) -> str:
    """Cavity and myocardial volume, and the four global strains, per frame (``curves.png``)."""
    from ..viz.plots import pyplot, save_png

    plt = pyplot()
    rows = report["frames"]
    use_time = all(r["time_ms"] is not None for r in rows)
    x = np.array([r["time_ms"] if use_time else r["frame"] for r in rows], float)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9.5, 3.4))
    a.plot(x, [r["cavity_ml"] for r in rows], "o-", ms=3, label="cavity")
    a.plot(x, [r["myocardium_ml"] for r in rows], "s-", ms=3, label="myocardium")
    if "rv" in report:
        a.plot(x, [r["rv_ml"] for r in rows], "^-", ms=3, label=f"RV cavity (RVEF {report['rv']['rvef_pct']:.1f} %)")
    for name, style in (("ed", "--"), ("es", ":")):
        f = report[f"{name}_frame"]
        xe = next(xx for xx, r in zip(x, rows) if r["frame"] == f)
        a.axvline(xe, color="0.4", ls=style, lw=1)
        a.text(xe, a.get_ylim()[1], f" {name.upper()}", va="top", fontsize=8)
    a.set_ylabel("volume (ml)")
    a.set_title(f"EF {report['ef_pct']:.1f} %, EDV {report['edv_ml']:.1f} ml, ESV {report['esv_ml']:.1f} ml", fontsize=9)
    a.legend(fontsize=8)
    for key, label in (("gls_endo_pct", "GLS endo"), ("gcs_endo_pct", "GCS endo"), ("gls_mid_pct", "GLS mid-wall"),
                       ("gcs_mid_pct", "GCS mid-wall")):
        b.plot(x, [r[key] for r in rows], lw=1.5, ls="-" if "endo" in key else "--", label=label)
    b.axhline(0, color="0.6", lw=0.8)
    b.set_ylabel("strain from ED (%)")
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.set_xlabel("time (ms)" if use_time else "frame")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def cycle_animation(vertices, F, path, fps: float = 10.0, dpi: int = 60, titles=None) -> str:
    """The mesh over the cycle as an animated GIF (matplotlib's animation writer with Pillow)."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    from ..io.atomic import atomic_path
    from ..viz.plots import _draw, pyplot

    plt = pyplot()
    vertices = np.asarray(vertices, float)
    fig = plt.figure(figsize=(3.6, 3.6))
    ax = fig.add_subplot(111, projection="3d")
    lo, hi = vertices.reshape(-1, 3).min(axis=0), vertices.reshape(-1, 3).max(axis=0)
    c, r = 0.5 * (lo + hi), 0.55 * float((hi - lo).max())

    def draw(k):
        ax.cla()
        _draw(ax, vertices[k], F)
        ax.set_xlim(c[0] - r, c[0] + r)
        ax.set_ylim(c[1] - r, c[1] + r)
        ax.set_zlim(c[2] - r, c[2] + r)
        ax.set_title(titles[k] if titles else f"frame {k}", fontsize=8)
        return []

    anim = FuncAnimation(fig, draw, frames=vertices.shape[0], blit=False)
    path = os.fspath(path)
    try:
        with atomic_path(path) as tmp:
            gif = tmp + ".gif"  # the writer picks the format from the name
            try:
                anim.save(gif, writer=PillowWriter(fps=fps), dpi=dpi)
                os.replace(gif, tmp)
            finally:
                if os.path.exists(gif):
                    os.remove(gif)
    finally:
        plt.close(fig)
    return path


def cycle_report(result) -> dict:
    """The report of a :class:`~meshrecon.cycle.CycleResult`: clinical numbers, per-frame curves, the AHA
    segments and every frame's fit summary (:func:`meshrecon.outputs.fit_report`)."""
    vol = result.volumes()
    st = result.strains()
    cav, myo = vol["cavity_ml"], vol["myocardium_ml"]
    edv, esv = float(cav[result.ed]), float(cav[result.es])
    rows = []
    for k, (f, r) in enumerate(zip(result.frames, result.results)):
        rep = fit_report(r)
        rows.append({
            "frame": int(f), "time_ms": None if result.time_step_ms is None else round(f * result.time_step_ms, 3),
            "cavity_ml": round(float(cav[k]), 3), "myocardium_ml": round(float(myo[k]), 3),
            **{f"{name}_pct": round(float(v[k]), 3) for name, v in st.items()},
            "dice": round(rep["dice"]["overall"], 4), "gar": rep["gar"], "evaluations": rep["evaluations"],
            "converged": rep["converged"], "stages_at_budget": rep["stages_at_budget"], "seconds": round(r.seconds, 3),
            "self_intersections": rep["mesh"]["self_intersections"],
        })
    return {
        "edv_ml": round(edv, 3), "esv_ml": round(esv, 3), "sv_ml": round(edv - esv, 3),
        "ef_pct": round(100.0 * (edv - esv) / edv, 3) if edv > 0 else None,
        "ed_frame": int(result.frames[result.ed]), "es_frame": int(result.frames[result.es]),
        "gls_pct": round(float(st["gls_endo"].min()), 3), "gcs_pct": round(float(st["gcs_endo"].min()), 3),
        "gls_mid_pct": round(float(st["gls_mid"].min()), 3), "gcs_mid_pct": round(float(st["gcs_mid"].min()), 3),
        "myocardium_ml_range_pct": round(float(100.0 * np.ptp(myo) / np.mean(myo)), 3),
        "aha": result.aha_rows(),
        "frames": rows,
        "evaluations": int(sum(r["evaluations"] for r in rows)),
        "seconds": round(result.seconds, 3),
        "time_step_ms": result.time_step_ms,
        "notes": list(result.notes),
        "self_intersecting_frames": [row["frame"] for row in rows if row["self_intersections"]],
        "units": "mm, ml, % (strain relative to ED); world (scanner) coordinates",
    }


def write_cycle_outputs(result, out_dir, force: bool = False, animation: bool = True, report: dict | None = None,
                        extra=None) -> dict:
    """Write a :class:`~meshrecon.cycle.CycleResult` to ``out_dir`` (see the module notes).

    ``report``: the report to write (default :func:`cycle_report`; a biventricular cycle's adds the
    RV); ``extra(folder, report)``: writes more files into the folder before the report is written
    (and names them in ``report["outputs"]``).

    Returns the report (as written).
    """
    with output_folder(out_dir, force) as tmp:
        report = json_safe(cycle_report(result) if report is None else report)
        t = result.results[0].template
        attrs = {"region": t.vertex_regions} if t.vertex_regions is not None else None
        os.mkdir(os.path.join(tmp, "frames"))
        names = []
        for f, r in zip(result.frames, result.results):
            names.append(os.path.join("frames", f"mesh_{f:03d}.ply"))
            write_mesh(os.path.join(tmp, names[-1]), r.V, r.F, attrs)
        P = [r.params for r in result.results]
        np.savez(os.path.join(tmp, "cycle.npz"), vertices=result.vertices, faces=result.F,
                 frames=np.asarray(result.frames), ed_frame=report["ed_frame"], es_frame=report["es_frame"],
                 phi=np.stack([p.phi for p in P]), q=np.stack([p.q for p in P]), s=np.array([p.s for p in P]),
                 t=np.stack([p.t for p in P]), template=t.name,
                 base_lift=np.stack([r.base_lift if r.base_lift is not None else np.zeros(3) for r in result.results]),
                 template_recipe=json.dumps(t.recipe) if t.recipe is not None else "")
        curves_table(report).to_csv(os.path.join(tmp, "curves.csv"), index=False)
        curves_plot(report, os.path.join(tmp, "curves.png"))
        from ..cycle.segments import bullseye_plot

        thick = [np.nan if row["thickening_pct"] is None else row["thickening_pct"] for row in report["aha"]]
        bullseye_plot(thick, os.path.join(tmp, "bullseye.png"), label="thickening ED to ES (%)", cmap="viridis",
                      title=f"wall thickening, frame {report['ed_frame']} to {report['es_frame']}")
        report["outputs"] = {"frames": names, "cycle": "cycle.npz", "curves": "curves.csv", "curves_plot": "curves.png",
                             "bullseye": "bullseye.png", "report": "report.json"}
        if animation:
            cycle_animation(result.vertices, result.F, os.path.join(tmp, "animation.gif"),
                            titles=[f"frame {f}" + (" (ED)" if f == report["ed_frame"] else " (ES)"
                                                    if f == report["es_frame"] else "") for f in result.frames])
            report["outputs"]["animation"] = "animation.gif"
        if extra is not None:
            extra(tmp, report)
        report["outputs"]["page"] = "report.html"
        write_report(os.path.join(tmp, "report.json"), report)
        from ..report import write_cycle_page

        write_cycle_page(tmp, title=f"meshrecon cycle: {os.path.basename(os.path.abspath(out_dir))}")
    return report
