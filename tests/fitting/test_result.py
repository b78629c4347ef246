"""A fit's result: the Dice on its labelled points (overall and per input, at moved points too) and the
world shifts of the slices it moved."""

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.options import Stage
from meshrecon.lv.phantoms import lax_slice, sax_stack

FAST = (Stage("pose", 0, 4.0, 2000, 15), Stage("ghd-9", 9, 2.0, 3000, 15))


@pytest.fixture(scope="module")
def result(ed):
    vols = [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch")]
    return fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, stages=FAST, shifts="inplane"))


def test_dice_on_the_samples_overall_and_per_input(result):
    d = result.dice_on_samples()
    assert set(d["per_input"]) == set(result.samples.sources) and len(d["per_input"]) == 2
    assert 0.7 < d["overall"] <= 1.0 and all(0.5 < v <= 1.0 for v in d["per_input"].values())
    far = result.samples.points + 200.0  # every point moved out of the mesh: no positive is inside
    assert result.dice_on_samples(far)["overall"] == 0.0


def test_the_shifted_slices_world_shifts(result):
    moved = result.slice_shifts()
    assert moved and all(k[0] == 0 for k in moved)  # the long-axis plane is the reference
    rows = {(i, k): row for (i, _, k), row in zip(result.samples.slices, result.shifts["slices"])}
    for key, w in moved.items():
        np.testing.assert_allclose(w, rows[key]["shift_world_mm"])
        assert w.shape == (3,)
