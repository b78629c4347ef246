import igl
import numpy as np
import pytest

import _meshes
from meshrecon.io.volumes import LabelVolume
from meshrecon.evaluation.metrics import evaluation_report, label_surface, mesh_dice, mesh_quality, slice_dices, surface_distances
from meshrecon.dvs.rasterize import mesh_labels


@pytest.fixture(scope="module")
def sphere_volume():
    V, F = _meshes.icosphere(4, radius=20.0)
    A = np.eye(4)
    A[:3, 3] = -30.0
    return V, F, mesh_labels([(V, F, 1)], A, (61, 61, 61))


def test_smoke_dice_of_a_mesh_with_its_own_rasterization(sphere_volume):
    """A smoke test only (1 by construction); the shifted-sphere test below is the real check."""
    V, F, vol = sphere_volume
    assert mesh_dice(V, F, vol, 1) == pytest.approx(1.0)


def test_dice_of_a_shifted_sphere_matches_analytic_overlap(sphere_volume):
    V, F, vol = sphere_volume
    d, R = 5.0, 20.0
    # overlap of two balls of radius R at distance d: pi (4R + d)(2R - d)^2 / 12
    lens = np.pi * (4 * R + d) * (2 * R - d) ** 2 / 12
    expected = 2 * lens / (2 * 4 / 3 * np.pi * R**3)
    assert mesh_dice(V + [d, 0, 0], F, vol, 1) == pytest.approx(expected, abs=0.01)


def test_chamfer_and_hausdorff_of_concentric_spheres():
    V, F = _meshes.icosphere(4, radius=10.0)
    out = surface_distances(V * 1.2, F, V, F, n_points=20000, seed=3)
    # every point of one sphere is 2 mm from the other (minus the polyhedral error)
    assert out["hausdorff_mm"] == pytest.approx(2.0, abs=0.15)
    assert out["hd95_mm"] == pytest.approx(2.0, abs=0.15)
    assert out["chamfer_mm"] == pytest.approx(2.0, abs=0.15)
    assert out["chamfer_sq_mm2"] == pytest.approx(8.0, abs=0.8)
    assert surface_distances(V * 1.2, F, V, F, n_points=20000, seed=3) == out  # seeded


def test_distances_cross_checked_against_exact_point_to_mesh(template_small):
    t = template_small
    B = t.V + np.array([1.0, -0.5, 0.7])
    out = surface_distances(B, t.F, t.V, t.F, n_points=30000, seed=1)
    # exact one-sided distances from area-uniform samples of each surface to the other mesh
    rng = np.random.default_rng(0)

    def samples(V, F, n):
        A = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
        f = rng.choice(len(F), n, p=A / A.sum())
        u, v = rng.random(n), rng.random(n)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        X = V[F[f]]
        return X[:, 0] + u[:, None] * (X[:, 1] - X[:, 0]) + v[:, None] * (X[:, 2] - X[:, 0])

    dab = np.sqrt(igl.point_mesh_squared_distance(samples(B, t.F, 30000), t.V, t.F)[0])
    dba = np.sqrt(igl.point_mesh_squared_distance(samples(t.V, t.F, 30000), B, t.F)[0])
    exact = 0.5 * (dab.mean() + dba.mean())
    assert out["chamfer_mm"] == pytest.approx(exact, rel=0.01)
    assert out["hausdorff_mm"] == pytest.approx(max(dab.max(), dba.max()), abs=0.05)


def test_empty_or_degenerate_inputs_are_errors_not_zero():
    V, F = _meshes.icosphere(2)
    with pytest.raises(ValueError, match="at least one face"):
        surface_distances(V, np.zeros((0, 3), int), V, F)
    with pytest.raises(ValueError, match="reference: vertices"):
        surface_distances(V, F, np.zeros((0, 3)), F)
    vol = LabelVolume(np.zeros((4, 4, 4), int), np.eye(4))
    with pytest.raises(ValueError, match="label value 1 not present"):
        mesh_dice(V, F, vol, 1)
    with pytest.raises(ValueError, match="not present"):
        label_surface(vol, 1)


def test_quality_flags():
    V, F = _meshes.icosphere(2)
    q = mesh_quality(V, F)
    assert q["watertight"] and q["manifold"] and not q["self_intersecting"] and q["genus"] == 0 and q["gar"] == 1.0
    # two interpenetrating spheres: self-intersecting
    V2 = np.vstack([V, V + [0.5, 0, 0]])
    F2 = np.vstack([F, F + V.shape[0]])
    assert mesh_quality(V2, F2)["self_intersecting"]
    assert mesh_quality(*_meshes.torus())["genus"] == 1


def test_label_surface_is_outward_and_in_world_mm(sphere_volume):
    _, _, vol = sphere_volume
    RV, RF = label_surface(vol, 1)
    r = np.linalg.norm(RV, axis=1)
    assert abs(r.mean() - 20.0) < 0.6
    from meshrecon.geometry import enclosed_volume

    assert enclosed_volume(RV, RF) > 0


def test_slice_dices_and_report_are_json_safe(lv_phantom, template_small):
    import json

    vols, Vw = lv_phantom
    sd = slice_dices(Vw, template_small.F, vols, 2)
    assert len(sd) >= 2 and all(s["dice"] >= 0.999 for s in sd)  # the mesh against its own rasterization
    rep = evaluation_report(Vw, template_small.F, vols[0], 2, slices=vols, n_points=5000)
    json.dumps(rep, allow_nan=False)
    assert rep["dice_3d"] >= 0.999 and rep["quality"]["watertight"]
