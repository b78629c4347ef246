"""Phantom data sets on disk: the shipped samples, realistic cases."""

import numpy as np
import pytest

from meshrecon.lv.phantoms import LABELS, end_diastole, end_systole, sax_stack, write_sample_set
from meshrecon.io.volumes import read_labels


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
