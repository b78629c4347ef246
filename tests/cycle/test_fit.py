"""``fit_cycle``: its arguments checked, every frame on the first frame's modes, a self-intersecting frame reported."""

import json

import numpy as np
import pytest

from meshrecon.cycle import fit_cycle
from meshrecon.fitting import FitOptions

from _cli import LABELS, run


def test_fit_cycle_and_warm_start_arguments_are_checked(ed):
    from meshrecon.fitting.fit import fit_labels
    from meshrecon.ghd.model import GHDParams
    from meshrecon.lv.phantoms import sax_stack

    views = [[object(), object(), object()]]
    with pytest.raises(ValueError, match="ed: frame 2 is not among the fitted frames 0..1"):
        fit_cycle(views, FitOptions(myo=2), frames=[0, 1], ed=2)
    with pytest.raises(ValueError, match=r"frames: indices must be in 0..2"):
        fit_cycle(views, FitOptions(myo=2), frames=[0, 3])
    bad = GHDParams(np.zeros((4, 3)), np.array([1.0, 0, 0, 0]), 1.0, np.zeros(3))
    with pytest.raises(ValueError, match=r"start: expected GHD coefficients of shape \(49, 3\)"):
        fit_labels([sax_stack(ed, n_slices=5)], FitOptions(myo=2, cavity=1, rv=3), start=bad)
    for bad_value in (0.0, -5.0):
        with pytest.raises(ValueError, match="myocardial_volume_ml"):
            FitOptions(myo=2, myocardial_volume_ml=bad_value)
    with pytest.raises(ValueError, match="incompressibility_weight"):
        FitOptions(myo=2, incompressibility_weight=-1.0)
    for band in (0.0, -1.0):
        with pytest.raises(ValueError, match="volume_band_pct"):
            fit_cycle(views, FitOptions(myo=2), frames=[0, 1], volume_band_pct=band)
    with pytest.raises(ValueError, match="volume_band_pct: expected a band below 50 %"):
        fit_cycle(views, FitOptions(myo=2), frames=[0, 1], volume_band_pct=60.0)
    with pytest.raises(ValueError, match="smoothness_weight"):
        fit_cycle(views, FitOptions(myo=2), frames=[0, 1], smoothness_weight=-1.0)


def test_every_frame_keeps_the_first_frames_mode_count():
    """The capacity rule counts the planes with myocardium: in the shipped cine's short-axis stack
    alone, ED has 8 of them (81 modes) and ES fewer (49). The later frames must keep the first
    frame's modes, which their warm start carries (this cycle once stopped on 'start: expected GHD
    coefficients of shape (49, 3) ... got (81, 3)')."""
    from meshrecon.io.cine import read_cine_inputs
    from meshrecon.lv.sample_data import sample_paths

    views = read_cine_inputs([sample_paths()["cine_sax"]])
    result = fit_cycle(views, FitOptions(myo=2, cavity=1, rv=3), frames=[0, 4], joint=False)
    assert {r.params.phi.shape for r in result.results} == {(81, 3)}


def test_a_frame_whose_surface_crosses_itself_is_reported(tmp_path, capsys, monkeypatch):
    """The real 25-frame cine's warm frames 10-13 folded the basal rim into the endocardium (2-5
    triangle pairs); the report names such frames and the command warns (here the count is faked)."""
    import meshrecon.evaluation.metrics as metrics
    from meshrecon.lv.sample_data import sample_paths

    monkeypatch.setattr(metrics, "self_intersections", lambda V, F: 3)
    rc, _, err = run(["cycle", sample_paths()["cine_sax"], *LABELS, "--frames", "0,4", "--no-joint", "--no-animation",
                      "--out", tmp_path / "c"], capsys)
    assert rc == 0, err
    assert "the fitted surface intersects itself in frame(s) 0 (3 triangle pairs), 4 (3 triangle pairs)" in err
    rep = json.loads((tmp_path / "c" / "report.json").read_text())
    assert rep["self_intersecting_frames"] == [0, 4]
