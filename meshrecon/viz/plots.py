"""Static pictures with matplotlib: mesh renders, the GHD mode gallery, convergence.

Everything renders on the CPU with matplotlib's Agg backend, so it works on a headless
machine without any GPU or display.
"""

from __future__ import annotations

import os

import numpy as np

from ..io.atomic import atomic_path

__all__ = ["render_mesh", "mode_gallery", "convergence_plot"]


def _quiet_missing_glyphs() -> None:
    """A title holding a file name in a script the font lacks (CJK, emoji) is drawn with boxes;
    matplotlib's warning about it (with its own source path) would reach the user's terminal."""
    import warnings

    warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from", category=UserWarning)


def pyplot():
    """matplotlib's pyplot on the Agg backend (no display needed)."""
    import matplotlib

    _quiet_missing_glyphs()
    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def agg_figure(figsize):
    """A matplotlib ``Figure`` on its own Agg canvas, without pyplot (cheaper to import and lay out)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    _quiet_missing_glyphs()
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _draw(ax, V, F, field=None, cmap="coolwarm", elev=15, azim=-60, clim=None):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    X = V[F]
    n = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    light = np.array([0.3, -0.5, 0.8])
    shade = 0.35 + 0.65 * np.clip(n @ (light / np.linalg.norm(light)), 0, 1)
    import matplotlib
    import matplotlib.colors as mcolors

    if field is None:
        rgb = np.tile([0.85, 0.55, 0.5], (F.shape[0], 1))
    else:
        fv = np.asarray(field, float)[F].mean(axis=1)
        lo, hi = clim if clim is not None else (np.min(fv), np.max(fv))
        if hi <= lo:
            hi = lo + 1.0
        rgb = matplotlib.colormaps[cmap](mcolors.Normalize(lo, hi)(fv))[:, :3]
    colours = np.clip(rgb * shade[:, None], 0, 1)
    ax.add_collection3d(Poly3DCollection(X, facecolors=colours, edgecolors="none"))
    c, r = V.mean(axis=0), 0.55 * np.ptp(V, axis=0).max()
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()


def save_png(fig, path, dpi) -> str:
    """Save a figure as PNG atomically and close it (a pyplot figure; a bare one needs no closing)."""
    path = os.fspath(path)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi)
    if getattr(fig.canvas, "manager", None) is not None:
        pyplot().close(fig)
    return path


def render_mesh(V, F, path, field=None, cmap="coolwarm", title=None, views=((15, -60), (15, 30)), dpi=90,
                clim=None) -> str:
    """Render a mesh (optionally coloured by a per-vertex field) to a PNG, from a few views."""
    plt = pyplot()
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    fig = plt.figure(figsize=(3.2 * len(views), 3.4))
    for i, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), i + 1, projection="3d")
        _draw(ax, V, F, field, cmap, elev, azim, clim)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def mode_gallery(basis, path, modes=range(1, 10), amplitude_mm: float = 8.0, dpi=80) -> str:
    """The GHD modes on the template (the paper's Fig. 3 "energy strips").

    Each panel pushes the template along one mode by ``amplitude_mm`` RMS along the
    vertex normals and colours it by the normal displacement (red outward, blue inward).
    """
    from ..geometry import vertex_normals

    plt = pyplot()
    modes = list(modes)
    n = vertex_normals(basis.V0, basis.F)
    cols = min(5, len(modes))
    rows = int(np.ceil(len(modes) / cols))
    fig = plt.figure(figsize=(2.6 * cols, 2.8 * rows))
    for i, k in enumerate(modes):
        u = basis.U[:, k]
        d = amplitude_mm * u / np.sqrt(np.mean(u * u))
        ax = fig.add_subplot(rows, cols, i + 1, projection="3d")
        lim = np.abs(d).max()
        _draw(ax, basis.V0 + d[:, None] * n, basis.F, d, "coolwarm", 10, -60, (-lim, lim))
        ax.set_title(f"mode {k}  (eigenvalue {basis.eigenvalues[k]:.3g})", fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi)


def convergence_plot(report: dict, path, dpi=90) -> str:
    """Objective per evaluation, stage by stage, from a fit report."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3))
    start = 0
    for st in report["stages"]:
        h = st.get("history") or []
        ax.plot(np.arange(start, start + len(h)), h, lw=1.2, label=f"{st['name']} ({st['n_evals']})")
        start += len(h)
    ax.set_xlabel("objective evaluation")
    ax.set_ylabel("soft Dice loss + penalties")
    ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path, dpi)
