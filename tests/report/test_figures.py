"""The QC pages' figures: slice panels cropped to the heart (a shifted slice drawn before and after), the
batch's thumbnail, PNG bytes and data URIs."""

import base64
import dataclasses

import numpy as np

from meshrecon.dvs.slicing import slice_plane
from meshrecon.lv.phantoms import lax_slice, sax_stack
from meshrecon.report.figures import crop_box, data_uri, png_bytes, slice_panels, thumbnail

PNG = b"\x89PNG\r\n\x1a\n"


def _mesh(ed):
    from meshrecon.evaluation.metrics import label_surface
    from meshrecon.lv.phantoms import dense_stack

    return label_surface(dense_stack(ed, spacing=(2.0, 2.0, 2.0)), 2)


def test_every_slice_gets_a_cropped_panel_and_a_shifted_one_says_so(ed):
    V, F = _mesh(ed)
    vols = [sax_stack(ed, n_slices=4), lax_slice(ed, "4ch")]
    panels = slice_panels(V, F, vols, shifts={(0, 1): np.array([2.0, 0.0, 0.0])})
    assert [(p["input_index"], p["slice"]) for p in panels] == [(0, 0), (0, 1), (0, 2), (0, 3), (1, 0)]
    assert [p["shifted"] for p in panels] == [False, True, False, False, False]
    assert all(p["png"][:8] == PNG and len(p["png"]) > 2000 for p in panels)


def test_a_panel_drawn_after_others_is_the_panel_drawn_alone(ed):
    """The panels share one figure, emptied between them: nothing of a slice (its contours, the shifted
    contour, its scale bar, its title) is left on the next one's picture."""
    V, F = _mesh(ed)
    sax, lax = sax_stack(ed, n_slices=4), lax_slice(ed, "4ch")
    after = slice_panels(V, F, [sax, lax], shifts={(0, 3): np.array([2.0, 0.0, 0.0])})[-1]
    alone = slice_panels(V, F, [lax])[0]
    assert np.array_equal(np.unique(sax.labels), np.unique(lax.labels))  # so the colours are the same
    assert after["png"] == alone["png"]


def test_the_crop_holds_the_labels_with_a_margin_or_the_whole_plane(ed):
    vol = sax_stack(ed, n_slices=4)
    pl = slice_plane(vol, 1)
    i0, i1, j0, j1 = crop_box(pl, [], margin_mm=5.0)
    lab = np.argwhere(pl.labels != 0)
    assert i0 <= lab[:, 0].min() and i1 > lab[:, 0].max() and j0 <= lab[:, 1].min() and j1 > lab[:, 1].max()
    assert (i1 - i0) < pl.shape[0] and (j1 - j0) < pl.shape[1]  # cropped: the heart is smaller than the field
    empty = dataclasses.replace(pl, labels=np.zeros_like(pl.labels))
    assert crop_box(empty, []) == (0, pl.shape[0], 0, pl.shape[1])


def test_a_thumbnail_and_a_data_uri(ed):
    V, F = _mesh(ed)
    png = thumbnail(V, F, [sax_stack(ed, n_slices=4)], size_px=90)
    assert png[:8] == PNG
    uri = data_uri(png)
    assert uri.startswith("data:image/png;base64,") and base64.b64decode(uri.split(",", 1)[1]) == png
    from meshrecon.viz.plots import agg_figure

    assert png_bytes(agg_figure((1, 1)))[:8] == PNG
