"""The base plane: its estimate from the labels, the rim's fields, and fits that tilt the rim to it."""

import numpy as np
import pytest

from meshrecon.fitting import FitOptions, fit_labels
from meshrecon.fitting.align import anatomical_frame
from meshrecon.fitting.base_plane import (UNSEEN_RISE, UNSEEN_SECTORS, base_plane, base_samples, on_base_plane, pixel_count,
                                          tilt_range, unseen_base)
from meshrecon.fitting.base_rim import rim_normal, rim_vertices
from meshrecon.fitting.options import Stage
from meshrecon.lv.phantoms import realistic_case
from meshrecon.outputs import fit_report


FAST = (Stage("pose", 0, 4.0, 2000, 20), Stage("ghd-9", 9, 2.0, 3000, 20))


def _angle(u, v):
    c = abs(float(u @ v)) / (np.linalg.norm(u) * np.linalg.norm(v))
    return float(np.degrees(np.arccos(min(1.0, c))))


@pytest.fixture(scope="module")
def case():
    return realistic_case(2)  # base tilted 20 degrees, 6 planes 14.7 mm apart, 4 long-axis planes


def test_the_long_axis_planes_give_the_tilted_base(case):
    vols = [case["sax"]] + case["lax"]
    frame = anatomical_frame(vols, 2, 1, 3)
    plane = base_plane(vols, frame, 2)
    ph = case["phantom"]
    assert plane.pixel_samples == 2 * len(case["lax"])  # both sides of every long-axis plane
    # measured: normal within 0.54 degrees, tilt 19.56 for 19.98
    assert _angle(plane.normal, ph.base_normal) < 1.0
    assert plane.tilt_deg(frame.long_axis) == pytest.approx(_angle(ph.base_normal, frame.long_axis), abs=0.8)
    assert plane.normal @ frame.long_axis > 0  # towards the base
    # the centre is on the frame's axis, and the frame moved there keeps its axial range in place
    d = plane.centre - frame.base_centre
    assert np.linalg.norm(d - (d @ frame.long_axis) * frame.long_axis) < 1e-9
    moved = on_base_plane(frame, plane)
    lo0 = frame.base_centre + frame.axial_range[0] * frame.long_axis
    lo1 = moved.base_centre + moved.axial_range[0] * moved.long_axis
    np.testing.assert_allclose(lo0, lo1, atol=1e-9)
    assert "base plane" in moved.notes[-1]


def test_a_short_axis_stack_alone_gives_the_base_by_a_censored_fit(case):
    from meshrecon.fitting.base_plane import _plane_fit

    frame = anatomical_frame([case["sax"]], 2, 1, 3)
    S = base_samples([case["sax"]], frame, 2)
    plane = base_plane([case["sax"]], frame, 2, S)
    tops = S[S[:, 5] == 0]  # the censored fit leaves out the ends of the top slice's arc of wall
    assert plane.pixel_samples == 0 and plane.n_samples == len(tops)  # not to a pixel: the rim will keep it
    assert _angle(plane.normal, case["phantom"].base_normal) < 1.2  # measured 0.67 degrees
    # the censored sectors are lower bounds: the plane passes at or above every one it was bound by
    A, C = tops[tops[:, 4] == 0], tops[tops[:, 4] == 1]
    (h, a, b), _ = _plane_fit(A, C)
    below = C[:, 2] - (h + a * C[:, 0] + b * C[:, 1])
    free, _ = _plane_fit(A)
    assert np.mean(below > 1e-6) < 0.5 and np.hypot(a, b) < np.hypot(*free[1:]) + 1.0


def test_what_each_kind_of_input_says_about_the_base(case):
    from meshrecon.io.volumes import LabelVolume

    sax = case["sax"]
    frame = anatomical_frame([sax] + case["lax"], 2, 1, 3)
    one = LabelVolume(sax.labels[:, :, 2:3].copy(), sax.affine @ _shift(2))
    assert base_samples([one], frame, 2).shape == (0, 6)  # one short-axis plane: nothing
    lax = base_samples(case["lax"][:1], frame, 2)
    assert lax.shape == (2, 6) and np.allclose(lax[:, 3], case["geometry"]["pixel_mm"], rtol=1e-3)
    assert not lax[:, 4].any() and not lax[:, 5].any()  # a long-axis plane shows where the wall ends: never censored
    stack = base_samples([sax], frame, 2)
    tops, ends = stack[stack[:, 5] == 0], stack[stack[:, 5] == 1]
    assert np.all(tops[:, 3] > 2 * case["geometry"]["pixel_mm"])  # to a slice step, not a pixel
    assert tops[:, 4].any() and not tops[:, 4].all()  # the stack starts below the tilted base
    assert len(ends) == 2 and not ends[:, 4].any()  # so its top slice holds an arc of wall, with two ends
    assert pixel_count(np.vstack([lax, stack]), [sax] + case["lax"]) == 2


def test_a_stack_above_the_base_shows_its_tilt_where_the_wall_ends():
    """Continued above the base, a stack's slices that the base crosses end their wall on the base:
    those ends fix the tilt from the short axis alone."""
    tall = realistic_case(3, sax_above_mm=16.0)
    ph, sax = tall["phantom"], tall["sax"]
    frame = anatomical_frame([sax], 2, 1, 3)
    S = base_samples([sax], frame, 2)
    ends = S[S[:, 5] == 1]
    assert len(ends) >= 4 and not S[:, 4].any()  # two or more slices cut; nothing censored
    ex = frame.septal - frame.long_axis * (frame.septal @ frame.long_axis)
    ex /= np.linalg.norm(ex)
    ey = np.cross(frame.long_axis, ex)
    P = frame.base_centre + ends[:, :1] * ex + ends[:, 1:2] * ey + ends[:, 2:3] * frame.long_axis
    X = ph.to_local(P)
    off = X[:, 2] - ph.base_height_at(X[:, 0], X[:, 1])  # the last wall pixel, just under the base
    assert np.all(off <= 0.5) and np.all(off > -6.0), off
    assert np.unique(np.round(ends[:, 2] / 4.0)).size >= 2  # at two heights or more
    plane = base_plane([sax], frame, 2, S)
    lo, hi = plane.tilt_range_deg
    truth = _angle(ph.base_normal, frame.long_axis)
    assert lo <= truth <= hi and hi - lo <= 10.0  # 15.5-21 here; 11.5-28 by the sector tops alone
    assert _angle(plane.normal, ph.base_normal) < 5.0  # 3.9; 3.2 without them (by the sector tops alone)


def test_samples_without_the_kind_column_are_sector_tops(case):
    vols = [case["sax"]] + case["lax"]
    frame = anatomical_frame(vols, 2, 1, 3)
    S = base_samples(vols, frame, 2)
    tops = S[S[:, 5] == 0]
    old, new = base_plane(vols, frame, 2, tops[:, :5]), base_plane(vols, frame, 2, tops)
    np.testing.assert_allclose(old.normal, new.normal, atol=1e-12)
    assert old.n_samples == new.n_samples and old.tilt_range_deg == new.tilt_range_deg


def test_tilt_range_is_what_the_samples_allow():
    rng = np.random.default_rng(3)
    x, y = rng.uniform(-30, 30, (2, 40))
    t = np.tan(np.radians(20.0)) * x + 2.0  # a plane tilted 20 degrees
    exact = np.stack([x, y, t, np.full(40, 1.5), np.zeros(40)], axis=1)  # to a pixel
    lo, hi = tilt_range(exact, tolerance_mm=0.0)
    assert lo <= 20.0 <= hi and hi - lo <= 3.0
    censored = exact.copy()
    censored[:, 4] = 1  # lower bounds only: any steeper plane and a flat one high enough fit too
    assert tilt_range(censored, tolerance_mm=0.0) == (0.0, 60.0)
    clash = exact.copy()
    clash[:20, 2] += 40.0  # two parallel planes 40 mm apart: no plane meets both within 2 mm
    assert tilt_range(clash, tolerance_mm=2.0) is None
    assert tilt_range(exact[:2]) is None


def test_a_short_axis_stack_alone_leaves_the_tilt_open_and_the_fit_says_so(case):
    ph = case["phantom"]
    alone = base_plane([case["sax"]], anatomical_frame([case["sax"]], 2, 1, 3), 2)
    assert alone.tilt_range_deg[0] <= 5.0 and alone.tilt_range_deg[1] >= 45.0
    vols = [case["sax"]] + case["lax"]
    frame = anatomical_frame(vols, 2, 1, 3)
    both = base_plane(vols, frame, 2)
    lo, hi = both.tilt_range_deg
    assert hi - lo < 12.0 and lo <= _angle(ph.base_normal, frame.long_axis) <= hi
    fast = dict(stages=FAST, shifts="none")
    r = fit_labels([case["sax"]], FitOptions(myo=2, cavity=1, rv=3, **fast))
    assert any("do not determine the base plane's tilt" in w for w in r.warnings)
    assert fit_report(r)["base"]["estimate"]["tilt_range_deg"] == list(alone.tilt_range_deg)
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, **fast))
    assert not any("base plane's tilt" in w for w in r.warnings)


def _shift(k):
    """The affine of slice ``k`` of a stack: a translation by ``k`` voxels along the third index."""
    T = np.eye(4)
    T[2, 3] = k
    return T


@pytest.mark.slow
def test_the_fit_tilts_the_rim_to_the_base_the_long_axis_planes_show(case):
    ph = case["phantom"]
    vols = [case["sax"]] + case["lax"]
    r = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3))
    flat = fit_labels(vols, FitOptions(myo=2, cavity=1, rv=3, base="none"))
    err = _angle(rim_normal(r.V, r.template), ph.base_normal)
    assert err < 5.0 < _angle(rim_normal(flat.V, flat.template), ph.base_normal) - 1.0 or err < 3.0
    rep = fit_report(r)
    assert rep["base"]["estimate"]["pixel_samples"] == 8
    assert abs(rep["base"]["rim_tilt_deg"] - _angle(ph.base_normal, ph.long_axis)) < 5.0
    assert r.base_lift is not None and flat.base_lift is None and "base" not in fit_report(flat)
    assert rep["dice"]["overall"] > fit_report(flat)["dice"]["overall"]


@pytest.mark.parametrize("name, below", [("ED_sax5", 0), ("ES_sax5", 1), ("ES_10mm", 3)])
def test_a_stack_whose_last_slice_holds_the_wall_all_round_does_not_show_its_base(name, below):
    """The real UK Biobank-style stacks: their last slice holds the wall in all but 0-3 of the 24 sectors (the
    outflow tract's notch): the base is unseen, expected square to the axis a third of a step above it."""
    from meshrecon.io.volumes import read_labels
    from _real import REAL

    vol = read_labels(REAL / "ukbb" / name / "input.nii.gz")
    frame = anatomical_frame([vol], 2, 1, 4)
    S = base_samples([vol], frame, 2)
    tops = S[S[:, 5] == 0]
    assert int(np.sum(tops[:, 4] == 0)) == below and unseen_base(S)
    plane = base_plane([vol], frame, 2, S)
    assert plane.unseen and _angle(plane.normal, frame.long_axis) < 1e-9
    step = float(np.median(tops[:, 3]))
    assert plane.step_mm == pytest.approx(step)
    censored = tops[tops[:, 4] == 1]  # half a step above the last slice's wall
    rise = float((plane.centre - frame.base_centre) @ frame.long_axis)
    assert rise == pytest.approx(np.mean(censored[:, 2]) + (UNSEEN_RISE - 0.5) * step)


def test_a_tilted_base_that_leaves_an_arc_is_not_unseen(case):
    """The realistic phantom's 20-degree base leaves 5 of 24 sectors below the stack's last slice: a tilt the
    censored fit recovers, not a notch."""
    frame = anatomical_frame([case["sax"]], 2, 1, 3)
    S = base_samples([case["sax"]], frame, 2)
    tops = S[S[:, 5] == 0]
    assert np.mean(tops[:, 4]) < UNSEEN_SECTORS and not unseen_base(S)
    assert not base_plane([case["sax"]], frame, 2, S).unseen


def test_the_fit_holds_an_unseen_rim_and_says_so():
    from meshrecon.io.volumes import read_labels
    from _real import REAL

    vol = read_labels(REAL / "ukbb" / "ED_sax5" / "input.nii.gz")
    r = fit_labels([vol], FitOptions(myo=2, cavity=1, rv=4, stages=FAST))
    assert any("holds the wall all round, so the base lies somewhere above it" in w for w in r.warnings)
    est = fit_report(r)["base"]["estimate"]
    assert est["unseen"] and est["tilt_deg"] == pytest.approx(0.0, abs=1e-6)
    # the rim's mean height ends near the expected plane (the prior's width is step / sqrt(12) = 5.8 mm)
    n = np.asarray(est["normal"])
    h = float(np.mean((r.V[rim_vertices(r.template)] - np.asarray(est["centre_mm"])) @ n))
    assert abs(h) < 3.0, h
