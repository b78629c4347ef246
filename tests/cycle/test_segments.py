"""AHA segments on the template and the bull's-eye."""

import numpy as np
import pytest

from meshrecon.cycle.segments import AHA_NAMES, aha_segments, bullseye_plot, segmental_analysis
from meshrecon.lv.template import REGION_BASE


def test_every_wall_vertex_has_a_segment(template_2000):
    t = template_2000
    seg = aha_segments(t.V, t.vertex_regions)
    assert np.all((seg == 0) == (t.vertex_regions == REGION_BASE))
    counts = np.bincount(seg, minlength=18)[1:]
    assert np.all(counts > 10) and len(AHA_NAMES) == 17
    # the template is symmetric about its long axis: the six sectors of a ring are alike
    assert counts[:6].max() < 1.5 * counts[:6].min() + 5 and counts[12:16].max() < 1.5 * counts[12:16].min() + 5
    # directions: septum +x, anterior +y, at a basal height
    z = -0.15 * (-t.V[t.vertex_regions == 0, 2].min())
    probes = np.array([[0.0, 30.0, z], [30.0, 0.0, z], [0.0, -30.0, z], [-30.0, 0.0, z]])
    got = aha_segments(np.vstack([t.V, probes]), np.concatenate([t.vertex_regions, [0, 0, 0, 0]]))[-4:]
    assert got.tolist() == [1, 2, 4, 5]  # anterior, anteroseptal (|angle| = 0 ties to the first septal), inferior, inferolateral


def test_segmental_analysis_of_a_uniform_contraction(template_2000):
    """Scaling the template radially by 0.8 about its axis: every segment shortens circumferentially by 20 %."""
    t = template_2000
    V1 = t.V * [0.8, 0.8, 1.0]
    out = segmental_analysis(np.stack([t.V, V1]), t, ed=0)
    rows = out["segments"]
    assert [r["segment"] for r in rows] == list(range(1, 18))
    for r in rows[:16]:
        assert r["circumferential_pct"][0] == pytest.approx(0.0, abs=1e-9)
        assert r["circumferential_pct"][1] == pytest.approx(-20.0, abs=1.0), r["name"]
        assert r["thickness_mm"][1] < r["thickness_mm"][0]  # the wall thins when only shrunk radially


def test_bullseye_writes_a_png_and_checks_its_input(tmp_path):
    p = bullseye_plot(np.linspace(-30, 40, 17), tmp_path / "b.png", title="t", label="%")
    with open(p, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="expected 17 segment values"):
        bullseye_plot(np.zeros(16), tmp_path / "c.png")
    assert not (tmp_path / "c.png").exists()
