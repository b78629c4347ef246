"""The report's ``base`` entry: the rim's fitted lift and tilt, and the labels' base plane it started from."""

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.options import Stage
from meshrecon.lv.phantoms import lax_slice, sax_stack
from meshrecon.outputs import base_summary

FAST = (Stage("pose", 0, 4.0, 2000, 15), Stage("ghd-9", 9, 2.0, 3000, 15))


def test_a_fit_whose_labels_show_the_base(ed):
    vols = [sax_stack(ed, n_slices=5), lax_slice(ed, "4ch"), lax_slice(ed, "2ch")]
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, stages=FAST))
    b = base_summary(r)
    assert len(b["lift_mm"]) == 3 and np.allclose(b["lift_mm"], np.round(r.base_lift, 3))
    assert 0.0 <= b["rim_tilt_deg"] < 30.0
    est = b["estimate"]
    assert est["pixel_samples"] > 0 and not est["unseen"] and len(est["normal"]) == 3
    assert est["tilt_deg"] == pytest.approx(r.base_plane.tilt_deg(r.frame.long_axis), abs=0.01)


def test_no_entry_without_a_rim_block(ed):
    r = fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3, stages=FAST[:1], base="none"))
    assert r.base_lift is None and base_summary(r) is None
