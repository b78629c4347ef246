"""The comparison table (paper Table 2) on the project's phantoms.

Rows: Interp+MC, Interp+MC+SM, Coord+DVS, GHD+DVS (the signed-distance occupancy, the
default), and GHD+DVS with the paper's quadratures, "GHD+DVS (vertex)" (eq. 3) and
"GHD+DVS (face)" (eq. 4). Columns: 3-D Dice against the dense truth, mean short- and
long-axis slice Dice, Chamfer (mm and squared), HD, HD95, GAR, face count, seconds, and
whether every stage of a fit ended by its tolerance (``converged``; marching cubes: empty). Cases: sparse (5 short-axis slices), sparse + 2 long-axis slices,
dense. Slice Dice is measured on a fixed set of short- and long-axis planes of the truth
phantom, whatever the method saw.
"""

from __future__ import annotations

import csv
import io
import os
import time

import numpy as np

from .._validate import as_choice
from .baselines import marching_cubes_mesh, taubin_smooth
from ..fitting import FitOptions, fit_labels
from .metrics import label_surface, mesh_dice, mesh_quality, slice_dices, surface_distances
from ..lv.phantoms import dense_stack, end_diastole, lax_slice, sax_stack

__all__ = ["METHODS", "CASES", "comparison_rows", "rows_to_markdown", "rows_to_csv"]

METHODS = ("Interp+MC", "Interp+MC+SM", "Coord+DVS", "GHD+DVS", "GHD+DVS (vertex)", "GHD+DVS (face)")
#: The occupancy each DVS row fits with.
_OCCUPANCY = {"Coord+DVS": "sdf", "GHD+DVS": "sdf", "GHD+DVS (vertex)": "vertex", "GHD+DVS (face)": "face"}
CASES = ("sparse-5", "sparse-5+2lax", "dense")
COLUMNS = ("case", "method", "dice_3d", "sax_dice", "lax_dice", "chamfer_mm", "chamfer_sq_mm2", "hd_mm", "hd95_mm",
           "gar", "faces", "seconds", "converged")


def _inputs(case, ed):
    if case == "sparse-5":
        return [sax_stack(ed, n_slices=5)]
    if case == "sparse-5+2lax":
        return [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    if case == "dense":
        return [dense_stack(ed)]
    as_choice(case, "case", CASES)


def _run(method, vols, myo=2):
    t0 = time.perf_counter()
    converged = ""
    if method.startswith("Interp+MC"):
        V, F = marching_cubes_mesh(vols[0], myo)  # marching cubes sees the stack only
        if method.endswith("+SM"):
            V, F = taubin_smooth(V, F)
    else:
        model = "coord" if method.startswith("Coord") else "ghd"
        r = fit_labels(vols, FitOptions(myo=myo, cavity=1, rv=3, model=model, occupancy=_OCCUPANCY[method]))
        V, F = r.V, r.F
        converged = "yes" if all(s.get("converged", True) for s in r.stages) else "no"
    return V, F, time.perf_counter() - t0, converged


def comparison_rows(cases=CASES, methods=METHODS, n_points: int = 20000, seed: int = 0, progress=None) -> list[dict]:
    """Run every method on every case; one dict per (case, method)."""
    for m in methods:
        as_choice(m, "method", METHODS)
    ed = end_diastole()
    truth = dense_stack(ed, spacing=(1.5, 1.5, 1.5))
    RV, RF = label_surface(truth, 2)
    eval_sax = [sax_stack(ed, n_slices=9, slice_spacing=8.0, tilt_deg=0.0)]
    eval_lax = [lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    rows = []
    for case in cases:
        vols = _inputs(case, ed)
        for method in methods:
            V, F, sec, converged = _run(method, vols)
            d = surface_distances(V, F, RV, RF, n_points=n_points, seed=seed)
            q = mesh_quality(V, F)
            sax = [s["dice"] for s in slice_dices(V, F, eval_sax, 2)]
            lax = [s["dice"] for s in slice_dices(V, F, eval_lax, 2)]
            rows.append({
                "case": case, "method": method, "dice_3d": mesh_dice(V, F, truth, 2),
                "sax_dice": float(np.mean(sax)), "lax_dice": float(np.mean(lax)),
                "chamfer_mm": d["chamfer_mm"], "chamfer_sq_mm2": d["chamfer_sq_mm2"], "hd_mm": d["hausdorff_mm"],
                "hd95_mm": d["hd95_mm"], "gar": q["gar"], "faces": q["faces"], "seconds": sec, "converged": converged,
                "watertight": q["watertight"], "genus": q["genus"],
            })
            if progress:
                progress(rows[-1])
    return rows


def _fmt(v, key):
    if isinstance(v, str):
        return v
    if key == "faces":
        return str(int(v))
    if key in ("seconds",):
        return f"{v:.1f}"
    if key in ("chamfer_mm", "chamfer_sq_mm2", "hd_mm", "hd95_mm"):
        return f"{v:.2f}"
    return f"{v:.3f}"


def rows_to_markdown(rows) -> str:
    head = ["case", "method", "3-D Dice", "SAX Dice", "LAX Dice", "Chamfer (mm)", "Chamfer² (mm²)", "HD (mm)",
            "HD95 (mm)", "GAR", "faces", "seconds", "converged"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k], k) for k in COLUMNS) + " |")
    return "\n".join(lines) + "\n"


def rows_to_csv(rows) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(COLUMNS) + ["watertight", "genus"], lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k) for k in w.fieldnames})
    return buf.getvalue()


def comparison_figure(rows, path) -> str:
    """Bar chart of 3-D Dice and GAR per method and case (PNG, atomic)."""
    from ..viz.plots import pyplot, save_png

    plt = pyplot()
    cases = list(dict.fromkeys(r["case"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    width = 0.8 / len(methods)
    for j, m in enumerate(methods):
        for ax, key in zip(axes, ("dice_3d", "gar")):
            vals = [next((r[key] for r in rows if r["case"] == c and r["method"] == m), np.nan) for c in cases]
            ax.bar(np.arange(len(cases)) + (j - (len(methods) - 1) / 2) * width, vals, width, label=m)
    for ax, title, lo in zip(axes, ("3-D Dice vs dense truth", "good-angle ratio (GAR)"), (0.7, 0.6)):
        ax.set_xticks(np.arange(len(cases)), cases)
        ax.set_ylim(lo, 1.0)
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return save_png(fig, path, 90)


def write_table(rows, folder) -> dict:
    """Write ``comparison.md``, ``comparison.csv`` and ``comparison.png`` into ``folder``."""
    from ..io.atomic import atomic_path

    os.makedirs(folder, exist_ok=True)
    out = {"comparison.png": comparison_figure(rows, os.path.join(folder, "comparison.png"))}
    for name, text in (("comparison.md", rows_to_markdown(rows)), ("comparison.csv", rows_to_csv(rows))):
        path = os.path.join(folder, name)
        with atomic_path(path) as tmp:
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
        out[name] = path
    return out
