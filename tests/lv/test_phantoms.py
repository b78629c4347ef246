import numpy as np
import pytest

from meshrecon.lv.phantoms import LABELS, dense_stack, end_diastole, end_systole, lax_slice, sax_stack, write_sample_set
from meshrecon.io.volumes import read_labels
from meshrecon.dvs.sampling import slice_axis


def test_analytic_volumes_match_voxel_counts(ed):
    d = dense_stack(ed, spacing=(1.0, 1.0, 1.0))
    vox = float(np.prod(d.spacing)) / 1000.0
    assert (d.labels == LABELS["cavity"]).sum() * vox == pytest.approx(ed.cavity_volume_ml, rel=0.01)
    assert (d.labels == LABELS["myocardium"]).sum() * vox == pytest.approx(ed.myocardial_volume_ml, rel=0.01)
    assert (d.labels == LABELS["rv"]).sum() > 0


def test_end_systole_contracts_and_keeps_the_wall(ed):
    es = end_systole(ed)
    ef = 1 - es.cavity_volume_ml / ed.cavity_volume_ml
    assert 0.45 < ef < 0.65
    assert es.myocardial_volume_ml == pytest.approx(ed.myocardial_volume_ml, rel=1e-3)
    assert es.endo[2] < ed.endo[2] and es.endo[0] < ed.endo[0]


def test_sax_stack_is_sparse_oblique_and_perpendicular_to_the_long_axis(ed):
    s = sax_stack(ed, n_slices=5, slice_spacing=16.0)
    assert s.shape[2] == 5 and slice_axis(s) == 2
    np.testing.assert_allclose(s.spacing, [1.5, 1.5, 16.0])
    normal = s.affine[:3, 2] / 16.0
    assert 0.99 < abs(normal @ ed.long_axis) < 0.9999  # tilted a few degrees
    assert abs(normal @ np.array([0, 0, 1.0])) < 0.95  # oblique in the scanner
    for k in range(5):
        assert (s.labels[:, :, k] == LABELS["myocardium"]).any()


def test_long_axis_slices_contain_the_apex(ed):
    for view in ("4ch", "2ch"):
        lax = lax_slice(ed, view)
        assert lax.shape[2] == 1
        P = lax.voxel_centres(lax.labels == LABELS["myocardium"])
        along = (P - ed.centre) @ ed.long_axis
        assert along.min() < -(ed.base_height + ed.epi[2]) + 3
        assert abs(lax.affine[:3, 2] @ ed.long_axis) < 1e-9
    with pytest.raises(ValueError, match="view: expected one of .4ch., .2ch., .3ch."):
        lax_slice(ed, "5ch")


def test_breath_hold_shifts_and_label_noise_change_the_labels(ed):
    clean = sax_stack(ed)
    shifted = sax_stack(ed, shift_mm=4.0, seed=2)
    noisy = sax_stack(ed, noise=0.3, seed=2)
    np.testing.assert_array_equal(clean.affine, shifted.affine)  # the header does not know
    assert (clean.labels != shifted.labels).mean() > 0.005
    changed = (clean.labels != noisy.labels).mean()
    assert 0.001 < changed < 0.05


def test_written_sample_set_round_trips(tmp_path):
    paths = write_sample_set(str(tmp_path / "s"))
    assert set(paths) >= {"ed_sax", "es_sax", "ed_lax_4ch", "ed_dense_truth"}
    v = read_labels(paths["ed_sax"])
    ref = sax_stack(end_diastole())
    np.testing.assert_array_equal(v.labels, ref.labels)
    np.testing.assert_allclose(v.affine, ref.affine, atol=1e-5)
    with pytest.raises(FileExistsError):
        write_sample_set(str(tmp_path / "s"))


def test_shipped_samples_regenerate_identically():
    from meshrecon.lv.sample_data import sample_folder
    import os

    v = read_labels(os.path.join(sample_folder(), "ed_sax.nii.gz"))
    np.testing.assert_array_equal(v.labels, sax_stack(end_diastole()).labels)
    es = read_labels(os.path.join(sample_folder(), "es_sax.nii.gz"))
    np.testing.assert_array_equal(es.labels, sax_stack(end_systole(end_diastole())).labels)
    from meshrecon.io.cine import read_cine
    from meshrecon.lv.phantoms import CINE_SAMPLE, cardiac_cycle, cine_stack

    cine = read_cine(os.path.join(sample_folder(), "cine_sax.nii.gz"))
    ref = cine_stack(cardiac_cycle(end_diastole(), CINE_SAMPLE["frames"]), CINE_SAMPLE["slices"], CINE_SAMPLE["spacing_mm"])
    assert len(cine) == CINE_SAMPLE["frames"] and cine.time_step_ms == pytest.approx(CINE_SAMPLE["time_step_ms"])
    for a, b in zip(cine, ref):
        np.testing.assert_array_equal(a.labels, b.labels)


def test_cardiac_cycle_is_incompressible_with_analytic_volumes(ed):
    from meshrecon.lv.phantoms import cardiac_cycle, contraction, cycle_strains, end_systole

    ph = cardiac_cycle(ed, 25)
    myo = np.array([p.myocardial_volume_ml for p in ph])
    cav = np.array([p.cavity_volume_ml for p in ph])
    assert np.ptp(myo) / myo.mean() < 1e-12  # the wall volume is constant to rounding
    assert int(np.argmax(cav)) == 0 and int(np.argmin(cav)) == 9  # ES at 35 % of the cycle
    assert cav[9] == pytest.approx(end_systole(ed).cavity_volume_ml, rel=0.01)
    assert contraction(0.0) == 0.0 and contraction(0.35) == pytest.approx(1.0) and contraction(1.0) == 0.0
    st = cycle_strains(ph)
    assert st["gls_endo"][0] == 0 and -20 < st["gls_endo"].min() < -10 and -35 < st["gcs_endo"].min() < -20
    assert np.all(st["gcs_mid"][1:] > st["gcs_endo"][1:])  # mid-wall shortens less than the endocardium
    with pytest.raises(ValueError, match="es_fraction"):
        contraction(0.2, 1.5)


def test_tilted_notched_base(ed):
    from dataclasses import replace

    from meshrecon.lv.phantoms import _cut_spheroid_volume

    assert _cut_spheroid_volume(ed.endo, ed.base_height, ed) / 1000 == pytest.approx(ed.cavity_volume_ml, rel=1e-4)
    t = replace(ed, base_tilt_deg=25.0, base_tilt_azimuth_deg=0.0, notch_mm=6.0, notch_azimuth_deg=90.0)
    # the base rises towards +x (the septum here) and dips at the notch (+y)
    up = t.to_world(np.array([[28.0, 0.0, 8.0]]))
    down = t.to_world(np.array([[-28.0, 0.0, -8.0]]))
    notch = t.to_world(np.array([[0.0, 28.0, -3.0]]))
    assert t.labels_at(up)[0] == LABELS["myocardium"] and ed.labels_at(up)[0] == 0
    assert t.labels_at(down)[0] == 0 and ed.labels_at(down)[0] == LABELS["myocardium"]
    assert t.labels_at(notch)[0] == 0 and ed.labels_at(notch)[0] == LABELS["myocardium"]
    assert np.degrees(np.arccos(t.base_normal @ t.long_axis)) == pytest.approx(25.0)
    # volumes under the tilted base: a dense voxel count agrees with the integral
    d = dense_stack(t, spacing=(1.0, 1.0, 1.0))
    vox = np.prod(d.spacing) / 1000.0
    assert np.sum(d.labels == LABELS["cavity"]) * vox == pytest.approx(t.cavity_volume_ml, rel=0.01)
    assert np.sum(d.labels == LABELS["myocardium"]) * vox == pytest.approx(t.myocardial_volume_ml, rel=0.02)


def test_realistic_cases_draw_realistic_geometry():
    from meshrecon.lv.phantoms import realistic_case

    views = set()
    for seed in range(6):
        c = realistic_case(seed)
        g = c["geometry"]
        assert 6 <= g["sax_planes"] <= 12 and 8.0 <= g["sax_spacing_mm"] <= 18.0 and 1.4 <= g["pixel_mm"] <= 1.8
        assert 15.0 <= g["base_tilt_deg"] <= 30.0 and 2 <= len(c["lax"]) <= 5 and 6.0 <= g["wall_mm"] <= 12.0
        assert c["sax"].shape[2] == g["sax_planes"] and all(v.shape[2] == 1 for v in c["lax"])
        assert all(np.any(v.labels == LABELS["myocardium"]) for v in [c["sax"]] + c["lax"])
        views |= set(g["lax_views"])
    assert {"4ch", "2ch", "3ch"} <= views
    assert realistic_case(3)["geometry"] == realistic_case(3)["geometry"]  # seeded


def test_a_realistic_stack_can_reach_above_the_base():
    from meshrecon.lv.phantoms import realistic_case

    plain, tall = realistic_case(2), realistic_case(2, sax_above_mm=16.0)
    a, b = plain["sax"], tall["sax"]
    extra = b.shape[2] - a.shape[2]
    assert extra >= 1 and tall["geometry"]["sax_planes"] == b.shape[2]
    np.testing.assert_array_equal(b.labels[:, :, :a.shape[2]], a.labels)  # the same planes below
    ph = tall["phantom"]
    top = b.voxel_to_world(np.array([[(b.shape[0] - 1) / 2, (b.shape[1] - 1) / 2, b.shape[2] - 1]]))[0]
    assert (top - ph.centre) @ ph.long_axis >= 16.0 - 1.0  # the top plane's centre above the base centre
    assert not (b.labels[:, :, -1] == 2).any()  # above the annulus: no myocardium


def test_a_realistic_stack_can_carry_breath_hold_shifts():
    from meshrecon.lv.phantoms import realistic_case

    plain, moved = realistic_case(4), realistic_case(4, shift_mm=2.0)
    assert not plain["shifts"].any() and plain["shifts"].shape == (plain["sax"].shape[2], 3)
    true = moved["shifts"]
    assert np.sqrt(np.mean(np.sum(true**2, axis=1))) == pytest.approx(2.0, rel=0.6)
    assert np.allclose(true @ moved["phantom"].long_axis, 0.0, atol=0.2 * np.abs(true).max())  # in-plane (stack tilt)
    assert not np.array_equal(plain["sax"].labels, moved["sax"].labels)
    assert all(np.array_equal(a.labels, b.labels) for a, b in zip(plain["lax"], moved["lax"]))  # the reference


def test_the_true_rim_lies_on_the_base_and_its_plane_leans_with_the_notch(ed):
    from dataclasses import replace

    X = ed.to_local(ed.base_rim(90))
    assert X.shape == (180, 3) and np.abs(X[:, 2]).max() < 1e-9  # a flat base: the rim is in its plane
    t = replace(ed, base_tilt_deg=20.0, base_tilt_azimuth_deg=30.0)
    rim = t.base_rim()
    X = t.to_local(rim)
    np.testing.assert_allclose(X[:, 2], t.base_height_at(X[:, 0], X[:, 1]), atol=1e-9)
    for (a, b, c), part in zip((t.endo, t.epi), (X[:360], X[360:])):  # on the two spheroids
        np.testing.assert_allclose((part[:, 0] / a) ** 2 + (part[:, 1] / b) ** 2 + ((part[:, 2] + t.base_height) / c) ** 2,
                                   1.0, atol=1e-9)

    from meshrecon.fitting.base_plane import plane_normal

    def lean(ph):
        n = plane_normal(ph.base_rim())
        return np.degrees(np.arccos(min(1.0, abs(n @ ph.base_normal))))

    assert lean(t) < 0.2  # without a notch the rim's plane is the base plane
    assert 1.5 < lean(replace(t, notch_mm=6.0, notch_azimuth_deg=45.0)) < 6.0  # a notch leans it
