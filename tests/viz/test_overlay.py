"""The overlay of a fit on its label slices: many slices thinned, labelled slices preferred."""

import numpy as np

from meshrecon.viz import overlay_panels, slice_overlay

from _png import read_png


def test_slice_overlay_thins_many_slices(tmp_path, lv_phantom, template_small):
    vols, Vw = lv_phantom
    assert len(overlay_panels(vols, max_panels=4)) == 4
    assert len(overlay_panels(vols)) == vols[0].shape[2] + 1
    read_png(slice_overlay(Vw, template_small.F, vols, tmp_path / "o.png", max_panels=6))


def test_overlay_panels_prefer_labelled_slices():
    from meshrecon.io.volumes import LabelVolume

    lab = np.zeros((8, 8, 40), np.int16)
    lab[2:5, 2:5, 15:25] = 1  # slices 15..24 labelled, the rest empty margin
    panels = overlay_panels([LabelVolume(lab, np.diag([1.0, 1.0, 2.0, 1.0]))], max_panels=6)
    assert len(panels) == 6 and all(15 <= k <= 24 for _, k in panels) and panels[0][1] == 15 and panels[-1][1] == 24
    few = overlay_panels([LabelVolume(lab, np.diag([1.0, 1.0, 2.0, 1.0]))], max_panels=12)  # more room than labels
    assert len(few) == 12 and few[0][1] == 0
