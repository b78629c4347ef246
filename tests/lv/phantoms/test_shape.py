"""The analytic phantom's shape: exact volumes, its tilted and notched base."""

import numpy as np
import pytest

from meshrecon.lv.phantoms import LABELS, dense_stack


def test_analytic_volumes_match_voxel_counts(ed):
    d = dense_stack(ed, spacing=(1.0, 1.0, 1.0))
    vox = float(np.prod(d.spacing)) / 1000.0
    assert (d.labels == LABELS["cavity"]).sum() * vox == pytest.approx(ed.cavity_volume_ml, rel=0.01)
    assert (d.labels == LABELS["myocardium"]).sum() * vox == pytest.approx(ed.myocardial_volume_ml, rel=0.01)
    assert (d.labels == LABELS["rv"]).sum() > 0


def test_tilted_notched_base(ed):
    from dataclasses import replace

    from meshrecon.lv.phantoms.shape import _cut_spheroid_volume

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

    from meshrecon.fitting.base_rim import plane_normal

    def lean(ph):
        n = plane_normal(ph.base_rim())
        return np.degrees(np.arccos(min(1.0, abs(n @ ph.base_normal))))

    assert lean(t) < 0.2  # without a notch the rim's plane is the base plane
    assert 1.5 < lean(replace(t, notch_mm=6.0, notch_azimuth_deg=45.0)) < 6.0  # a notch leans it
