"""The biventricular phantom: its labels, its RV volume by two grids, its end-systole and cycle."""

import numpy as np
import pytest

from meshrecon.biv.phantom import biv_cycle, biv_end_systole, biv_phantom
from meshrecon.lv.phantoms import LABELS


def test_labels_rv_cavity_against_the_lv_and_no_free_wall_by_default():
    ph = biv_phantom()
    rng = np.random.default_rng(0)
    X = rng.uniform([-40, -50, -100], [70, 50, 10], (200000, 3))
    lab = ph.labels_at(ph.to_world(X))
    assert set(np.unique(lab)) == {0, LABELS["cavity"], LABELS["myocardium"], LABELS["rv"]}
    rv = X[lab == LABELS["rv"]]
    assert rv[:, 0].mean() > 20  # on the septal side
    e = ph.epi
    q = (rv[:, 0] / e[0]) ** 2 + (rv[:, 1] / e[1]) ** 2 + ((rv[:, 2] + ph.base_height) / e[2]) ** 2
    assert q.min() > 1.0  # outside the LV's epicardium


def test_rv_volume_converges_with_the_grid():
    ph = biv_phantom()
    assert ph.rv_volume_ml(0.5) == pytest.approx(ph.rv_volume_ml(0.25), rel=0.002)  # 120.37 ml


def test_the_free_wall_is_labelled_when_asked():
    ph = biv_phantom(rv_wall_mm=4.0)
    # along the free wall's outward axis at z = -32 (under the tilted base): cavity, 4 mm of wall, background
    c = np.asarray(ph.rv_centre) + [0.0, 0.0, -20.0]
    a = ph.rv_axes[0] * np.sqrt(1 - (20.0 / ph.rv_axes[2]) ** 2)  # the ellipsoid's x half-width at that height
    P = np.array([c + [a - 2.0, 0, 0], c + [a + 1.5, 0, 0], c + [a + 6.0, 0, 0]])
    assert list(ph.labels_at(ph.to_world(P))) == [LABELS["rv"], 4, 0]


def test_end_systole_shrinks_the_rv_and_the_cycle_moves_between():
    ed = biv_phantom()
    es = biv_end_systole(ed)
    assert 0.4 < es.rv_volume_ml() / ed.rv_volume_ml() < 0.6  # RVEF 52 %
    frames = biv_cycle(ed, n_frames=6)
    vols = [f.rv_volume_ml(1.0) for f in frames]
    assert vols[0] == pytest.approx(ed.rv_volume_ml(1.0)) and min(vols) < 0.7 * vols[0]
    assert frames[2].phase == "frame 2"
