"""The pictures of a QC page: slice overlays cropped to the heart with a scale bar, thumbnails, small plots.

Every picture is a PNG returned as bytes (embedded in the page as a ``data:`` URI, so a report is
one file) or written beside the page (thumbnails of a batch, which the index links).
"""

from __future__ import annotations

import base64
import io

import numpy as np

from ..dvs.slicing import slice_contours, slice_plane
from ..viz.overlay import LABEL_COLOURS, overlay_panels
from ..viz.plots import agg_figure

__all__ = ["LABEL_COLOURS", "MESH_COLOUR", "SHIFTED_COLOUR", "crop_box", "slice_panels", "thumbnail", "data_uri",
           "png_bytes"]

#: The fitted mesh's contour, and the contour before the slice shifts were applied.
MESH_COLOUR = "#2ecc71"
SHIFTED_COLOUR = "#ff66ff"
#: Margin (mm) around the labels and the contour when a slice is cropped to the heart.
CROP_MARGIN_MM = 12.0


def png_bytes(fig, dpi: int = 80) -> bytes:
    """A bare (Agg) figure as PNG bytes."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def data_uri(png: bytes) -> str:
    """A PNG as a ``data:`` URI for an ``<img src>``."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _pixel_mm(plane):
    o, e = plane.origin, plane.pixels
    du = np.linalg.norm(e[1, 0] - o) if plane.shape[0] > 1 else 1.0
    dv = np.linalg.norm(e[0, 1] - o) if plane.shape[1] > 1 else 1.0
    return float(du), float(dv)


def crop_box(plane, contours, margin_mm: float = CROP_MARGIN_MM):
    """``(i0, i1, j0, j1)`` pixel bounds of the labels and contours on ``plane``, with a margin; the
    whole plane when it holds neither."""
    pts = [np.argwhere(plane.labels != 0)]
    pts += [uv for _, uv in contours]
    pts = [p for p in pts if p.size]
    I, J = plane.shape
    if not pts:
        return 0, I, 0, J
    P = np.vstack(pts)
    du, dv = _pixel_mm(plane)
    mi, mj = margin_mm / du, margin_mm / dv
    return (int(max(0, np.floor(P[:, 0].min() - mi))), int(min(I, np.ceil(P[:, 0].max() + mi) + 1)),
            int(max(0, np.floor(P[:, 1].min() - mj))), int(min(J, np.ceil(P[:, 1].max() + mj) + 1)))


def _draw_panel(ax, plane, values, contours, before, title, scale_bar=True):
    from matplotlib.colors import ListedColormap

    cmap = ListedColormap([LABEL_COLOURS[i % len(LABEL_COLOURS)] for i in range(len(values))])
    i0, i1, j0, j1 = crop_box(plane, contours + before)
    img = np.searchsorted(values, plane.labels)[i0:i1, j0:j1]
    ax.imshow(img.T, origin="lower", cmap=cmap, vmin=0, vmax=max(len(values) - 1, 1), interpolation="nearest",
              extent=(i0 - 0.5, i1 - 0.5, j0 - 0.5, j1 - 0.5))
    for colour, loops, style in ((SHIFTED_COLOUR, before, "--"), (MESH_COLOUR, contours, "-")):
        for _, uv in loops:
            loop = np.vstack([uv, uv[:1]])
            ax.plot(loop[:, 0], loop[:, 1], style, color=colour, lw=1.3)
    ax.set_xlim(i0 - 0.5, i1 - 0.5)
    ax.set_ylim(j0 - 0.5, j1 - 0.5)
    ax.axis("off")
    if scale_bar:
        du, _ = _pixel_mm(plane)
        bar_mm = 10.0 if (i1 - i0) * du > 30 else 5.0
        x0, y0 = i0 + 0.05 * (i1 - i0), j0 + 0.06 * (j1 - j0)
        ax.plot([x0, x0 + bar_mm / du], [y0, y0], color="white", lw=2.5, solid_capstyle="butt")
        ax.text(x0 + 0.5 * bar_mm / du, y0 + 0.03 * (j1 - j0), f"{bar_mm:g} mm", color="white", fontsize=7,
                ha="center", va="bottom")
    if title:  # a plain text, not ax.set_title: placing a title measures the (hidden) tick labels
        ax.annotate(title, (0.5, 1.0), xycoords="axes fraction", xytext=(0, 6), textcoords="offset points",
                    fontsize=8, ha="center", va="baseline")


def slice_panels(V, F, volumes, shifts=None, max_panels: int = 24, size_in: float = 2.4, dpi: int = 80):
    """One cropped overlay per slice: ``[{"input", "slice", "png"}]`` (PNG bytes).

    The labels in categorical colours, the mesh's contour (green) and, where ``shifts``
    (``{(input index, slice index): world shift}``) moved a slice, the contour where the slice
    was before the correction (dashed magenta) and the one at its corrected position; a 10 mm
    (or 5 mm) scale bar.
    """
    panels = overlay_panels(volumes, max_panels)
    planes = {(i, k): slice_plane(volumes[i], k) for i, k in panels}
    values = np.unique(np.concatenate([np.unique(pl.labels) for pl in planes.values()] + [[0]]))
    # one figure and one axes for every panel, emptied between them: a new axes builds its tick
    # machinery (about 25 ms) even with its axis off, and the panels of a page are all the same size
    fig = agg_figure((size_in, size_in))
    ax = fig.add_axes([0.0, 0.0, 1.0, 0.9])
    out = []
    for i, k in panels:
        pl = planes[(i, k)]
        d = (shifts or {}).get((i, k))
        contours = slice_contours(V if d is None else V + d, F, pl)
        before = slice_contours(V, F, pl) if d is not None else []
        _draw_panel(ax, pl, values, contours, before, f"{volumes[i].name} [{k}]" + (" (shifted)" if d is not None
                                                                                      else ""))
        out.append({"input": volumes[i].name, "input_index": i, "slice": k, "shifted": d is not None,
                    "png": png_bytes(fig, dpi)})
        for artist in [*ax.images, *ax.lines, *ax.texts]:
            artist.remove()
    return out


def thumbnail(V, F, volumes, size_px: int = 120) -> bytes:
    """A small PNG of the slice that holds the most labelled pixels (the batch index's picture)."""
    from ..dvs.sampling import slice_axis

    counts = []
    for i, vol in enumerate(volumes):
        ax = slice_axis(vol)
        per_slice = np.count_nonzero(vol.labels, axis=tuple(a for a in range(3) if a != ax))
        counts.append((int(per_slice.max()), i, int(np.argmax(per_slice))))
    _, i, k = max(counts)
    pl = slice_plane(volumes[i], k)
    values = np.unique(np.concatenate([np.unique(pl.labels), [0]]))
    fig = agg_figure((size_px / 60.0, size_px / 60.0))
    ax = fig.add_axes([0.0, 0.0, 1.0, 1.0])
    _draw_panel(ax, pl, values, slice_contours(V, F, pl), [], None, scale_bar=False)
    return png_bytes(fig, 60)
