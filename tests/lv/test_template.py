import os

import numpy as np
import pytest

from meshrecon import geometry as G
from meshrecon.io.meshes import read_mesh, write_mesh
from meshrecon.lv.template import (
    REGION_BASE,
    REGION_ENDO,
    REGION_EPI,
    LVShape,
    load_template,
    lv_template,
)
from meshrecon.geometry.topology import mesh_report
from _paths import ROOT


SAMPLES = os.path.join(ROOT, "data_samples")


def test_typical_adult_dimensions(template_2000):
    t = template_2000
    ext = np.ptp(t.V, axis=0)
    assert 65 < ext[0] < 75  # epicardial diameter at the widest, mm
    assert 85 < ext[2] < 95  # apex to base, mm
    np.testing.assert_allclose(t.anatomy.apex, [0, 0, t.V[:, 2].min()], atol=1e-9)
    assert abs(t.V[:, 2].max()) < 1e-9  # base plane at z = 0


def test_regions_are_consistent(template_2000):
    t = template_2000
    assert set(np.unique(t.vertex_regions)) == {REGION_ENDO, REGION_EPI, REGION_BASE}
    assert set(np.unique(t.face_regions)) == {REGION_ENDO, REGION_EPI, REGION_BASE}
    n = G.face_normals(t.V, t.F)
    base = t.face_regions == REGION_BASE
    np.testing.assert_allclose(n[base], np.tile([0, 0, 1.0], (base.sum(), 1)), atol=1e-12)
    # faces of a wall use only vertices of that wall (rim faces may touch both circles)
    for reg in (REGION_ENDO, REGION_EPI):
        assert np.all(t.vertex_regions[t.F[t.face_regions == reg]] == reg)
    # the endocardial surface has exactly one boundary loop: the basal ring
    endo = t.F[t.face_regions == REGION_ENDO]
    assert mesh_report(t.V, endo).n_boundary_edges == np.sum(
        (t.vertex_regions == REGION_ENDO) & (np.abs(t.V[:, 2]) < 1e-9)
    )


def test_frames_are_orthonormal_and_point_the_right_way(template_2000):
    t = template_2000
    Fr = t.frames
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", Fr, Fr), np.broadcast_to(np.eye(3), Fr.shape), atol=1e-9)
    nv = G.vertex_normals(t.V, t.F)
    lon, rad = Fr[:, 0], Fr[:, 2]
    interior = lambda reg: (t.vertex_regions == reg) & (t.V[:, 2] < -3.0)  # noqa: E731
    epi, endo = interior(REGION_EPI), interior(REGION_ENDO)
    assert np.min(np.sum(rad[epi] * nv[epi], axis=1)) > 0.95  # transmural = outward on epi
    assert np.max(np.sum(rad[endo] * nv[endo], axis=1)) < -0.95  # and into the wall on endo
    side = (np.hypot(t.V[:, 0], t.V[:, 1]) > 5) & (epi | endo)
    assert np.min(lon[side, 2]) > 0  # longitudinal points from apex to base


def test_custom_shape_and_bad_shapes():
    s = LVShape(endo_radius=20, endo_length=50, epi_radius=27, epi_length=56, base_height=10)
    t = lv_template(1500, s)
    assert G.enclosed_volume(t.V, t.F) / 1000 == pytest.approx(s.myocardial_volume_ml, rel=5e-3)
    with pytest.raises(ValueError, match="enclose"):
        LVShape(endo_radius=40)
    with pytest.raises(ValueError, match="base_height"):
        LVShape(base_height=80.0)
    with pytest.raises(ValueError, match="shape.endo_radius"):
        LVShape(endo_radius=-1.0)


def test_bad_face_counts():
    with pytest.raises(ValueError, match="n_faces"):
        lv_template(100)
    with pytest.raises(TypeError, match="n_faces"):
        lv_template(2000.5)


def test_deterministic_and_matches_shipped_sample(tmp_path):
    a, b = lv_template(2000), lv_template(2000)
    np.testing.assert_array_equal(a.V, b.V)
    np.testing.assert_array_equal(a.F, b.F)
    shipped = read_mesh(os.path.join(SAMPLES, "lv_template_2000.ply"))
    np.testing.assert_array_equal(shipped.V, a.V)
    np.testing.assert_array_equal(shipped.F, a.F)
    np.testing.assert_array_equal(shipped.vertex_attributes["region"], a.vertex_regions)


@pytest.mark.parametrize("ext", ["ply", "obj", "off"])
def test_load_template_round_trip(tmp_path, template_small, ext):
    p = tmp_path / f"t.{ext}"
    write_mesh(p, template_small.V, template_small.F,
               {"region": template_small.vertex_regions} if ext == "ply" else None)
    t = load_template(p)
    np.testing.assert_array_equal(t.V, template_small.V)
    np.testing.assert_array_equal(t.F, template_small.F)
    assert t.notes == ()
    if ext == "ply":
        np.testing.assert_array_equal(t.vertex_regions, template_small.vertex_regions)


def test_load_template_flips_inward_and_refuses_broken(tmp_path, template_small):
    V, F = template_small.V, template_small.F
    p = tmp_path / "inward.obj"
    write_mesh(p, V, F[:, ::-1])
    t = load_template(p)
    assert any("flipped" in n for n in t.notes)
    assert G.enclosed_volume(t.V, t.F) > 0
    q = tmp_path / "holey.obj"
    write_mesh(q, V, F[3:])
    with pytest.raises(ValueError, match="holey.obj.*not closed"):
        load_template(q)
    bad = F.copy()
    bad[5] = bad[5, ::-1]
    r = tmp_path / "mixed.off"
    write_mesh(r, V, bad)
    with pytest.raises(ValueError, match="inconsistently oriented"):
        load_template(r)
    s = tmp_path / "badregion.ply"
    write_mesh(s, V, F, {"region": np.full(V.shape[0], 7)})
    with pytest.raises(ValueError, match="region"):
        load_template(s)
