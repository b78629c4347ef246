"""Slice overlays: every input slice with its labels and the mesh's cross-section contour.

The view a clinician checks first. Contours are the mesh cut by each image plane
(:func:`meshrecon.dvs.slicing.slice_contours`), drawn in pixel coordinates over the label
image, so what you see is exactly what the fit was compared with.
"""

from __future__ import annotations

import numpy as np

from ..dvs.sampling import slice_axis
from ..dvs.slicing import slice_contours, slice_plane
from .plots import agg_figure, save_png

__all__ = ["LABEL_COLOURS", "overlay_panels", "slice_overlay"]

#: Categorical colours of the label values (0 background black; then red, yellow, blue, ...): each value
#: its own hue, never a ramp, so neighbouring labels cannot look alike.
LABEL_COLOURS = ["#000000", "#c0392b", "#f1c40f", "#2980b9", "#8e44ad", "#16a085", "#d35400", "#7f8c8d"]


def overlay_panels(volumes, max_panels: int = 24):
    """The slices to draw: every slice of every input, thinned evenly beyond ``max_panels``, the
    slices with a label first (a dense volume's empty margin slices are only drawn if room is left).

    Returns a list of ``(volume index, slice index)`` in input and slice order.
    """
    all_panels = [(i, k) for i, v in enumerate(volumes) for k in range(v.shape[slice_axis(v)])]
    if len(all_panels) <= max_panels:
        return all_panels
    labelled = []
    for i, v in enumerate(volumes):
        ax = slice_axis(v)
        other = tuple(a for a in range(3) if a != ax)
        labelled += [(i, int(k)) for k in np.flatnonzero(np.any(v.labels != 0, axis=other))]
    pool = labelled if len(labelled) >= max_panels else all_panels
    idx = np.unique(np.linspace(0, len(pool) - 1, max_panels).round().astype(int))
    return [pool[j] for j in idx]


def slice_overlay(V, F, volumes, path, max_panels: int = 24, title: str | None = None, dpi: int = 80,
                  shifts: dict | None = None) -> str:
    """Draw the mesh contours over the label slices and save a PNG (atomically).

    Parameters
    ----------
    V : (n, 3) float ndarray
        Mesh vertices in world mm.
    F : (m, 3) int ndarray
    volumes : sequence of LabelVolume
    path : str
        Output ``.png``.
    max_panels : int
        Largest number of panels (slices beyond it are thinned evenly).
    shifts : dict, optional
        ``{(input index, slice index): world shift (3,)}``: draw those slices at their
        corrected positions (the mesh is cut where the slice content really was).

    Returns
    -------
    str
        The path written.
    """
    from matplotlib.colors import ListedColormap

    panels = overlay_panels(volumes, max_panels)
    n = len(panels)
    cols = min(6, n)
    rows = int(np.ceil(n / cols))
    # a bare Agg figure with fixed margins: no pyplot, no tight layout, titles as plain text (the
    # layout machinery measured every tick of every panel: 1.2 s of the 1.8 s of a 24-panel overlay)
    head = 0.35 if title else 0.0
    fig = agg_figure((2.6 * cols, 2.6 * rows + head))
    top = 1.0 - (head + 0.2) / (2.6 * rows + head)
    axes = fig.subplots(rows, cols, squeeze=False,
                        gridspec_kw=dict(left=0.01, right=0.99, bottom=0.01, top=top, wspace=0.04, hspace=0.1))
    planes = {(i, k): slice_plane(volumes[i], k) for i, k in panels}
    # colour index of a label = its rank among the values drawn (no table sized by the largest value)
    values = np.unique(np.concatenate([np.unique(pl.labels) for pl in planes.values()]))
    cmap = ListedColormap([LABEL_COLOURS[i % len(LABEL_COLOURS)] for i in range(len(values))])
    for ax in axes.ravel():
        ax.axis("off")
    for ax, (i, k) in zip(axes.ravel(), panels):
        vol = volumes[i]
        pl = planes[(i, k)]
        img = np.searchsorted(values, pl.labels)
        ax.imshow(img.T, origin="lower", cmap=cmap, vmin=0, vmax=max(len(values) - 1, 1), interpolation="nearest")
        d = (shifts or {}).get((i, k))
        for _, uv in slice_contours(V if d is None else V + d, F, pl):
            loop = np.vstack([uv, uv[:1]])
            ax.plot(loop[:, 0], loop[:, 1], color="#2ecc71", lw=1.2)
        ax.text(0.5, 1.01, f"{vol.name} [{k}]", fontsize=7, ha="center", va="bottom", transform=ax.transAxes)
    if title:
        fig.text(0.5, 1.0 - 0.1 / (2.6 * rows + head), title, fontsize=9, ha="center", va="top")
    return save_png(fig, path, dpi)
