import numpy as np
import pytest

import _meshes
from meshrecon.dvs.occupancy import SignedDistance, SoftOccupancy, VertexQuadrature
from meshrecon.dvs.slicing import plane_section, slice_contours, slice_occupancy, slice_plane
from meshrecon.testing import check_vjp


def test_sphere_section_is_a_circle():
    V, F = _meshes.icosphere(4, radius=10.0)
    loops = plane_section(V, F, [0, 0, 6.0], [0, 0, 2.0])
    assert len(loops) == 1
    r = np.linalg.norm(loops[0][:, :2], axis=1)
    np.testing.assert_allclose(r, 8.0, rtol=5e-3)
    np.testing.assert_allclose(loops[0][:, 2], 6.0)
    assert plane_section(V, F, [0, 0, 20.0], [0, 0, 1.0]) == []


def test_template_short_and_long_axis_sections(template_2000):
    t = template_2000
    sax = plane_section(t.V, t.F, [0, 0, -30.0], [0, 0, 1.0])
    assert len(sax) == 2  # epicardium and endocardium
    radii = sorted(np.linalg.norm(l[:, :2], axis=1).mean() for l in sax)
    assert radii[0] < radii[1] and 20 < radii[0] < 30 < radii[1] < 40
    lax = plane_section(t.V, t.F, [0, 0, 0.0], [1.0, 0, 0])
    assert len(lax) == 1  # the myocardial horseshoe is one closed loop through the base


def test_vertices_on_the_plane_do_not_break_loops():
    V, F = _meshes.icosphere(2)
    loops = plane_section(V, F, [0, 0, 0.0], [0, 0, 1.0])  # passes through vertices
    assert len(loops) == 1 and len(loops[0]) >= 8


def test_slice_plane_matches_voxel_centres(lv_phantom):
    vols, _ = lv_phantom
    sax = vols[0]
    pl = slice_plane(sax, 4)
    assert pl.shape == sax.shape[:2]
    ref = sax.voxel_centres(np.isin(np.indices(sax.shape)[2], [4]))
    np.testing.assert_allclose(pl.pixels.reshape(-1, 3), ref)
    np.testing.assert_array_equal(pl.labels, sax.labels[:, :, 4])
    assert abs(np.dot(pl.normal, sax.affine[:3, 0])) < 1e-9
    with pytest.raises(ValueError, match="index"):
        slice_plane(sax, 99)


def test_slice_contours_lie_between_label_pixels(lv_phantom, template_small):
    vols, Vw = lv_phantom
    pl = slice_plane(vols[0], 5)
    cs = slice_contours(Vw, template_small.F, pl)
    assert len(cs) == 2
    for world, uv in cs:
        back = pl.origin + uv[:, :1] * (pl.pixels[1, 0] - pl.origin) + uv[:, 1:] * (pl.pixels[0, 1] - pl.origin)
        np.testing.assert_allclose(back, world, atol=1e-9)
        assert np.all((uv > -1) & (uv < np.array(pl.shape)))


@pytest.mark.parametrize("occ", [SoftOccupancy(VertexQuadrature(method="dense"), beta=6.0), SignedDistance(2.0)],
                         ids=["vertex", "sdf"])
def test_soft_slice_mask_and_its_vjp(occ, lv_phantom, template_small):
    vols, Vw = lv_phantom
    pl = slice_plane(vols[0], 5)
    mask, vjp = slice_occupancy(Vw, template_small.F, pl, occ)
    assert mask.shape == pl.shape
    hard = mask > 0.5
    dice = 2 * np.sum(hard & (pl.labels == 2)) / (hard.sum() + (pl.labels == 2).sum())
    assert dice > 0.8
    # pixels near the surface, away from the wall's medial surface where distances kink
    px = pl.pixels.reshape(-1, 3)
    d = np.sqrt(_meshes.igl.point_mesh_squared_distance(px, Vw, template_small.F)[0])
    near = np.flatnonzero((d > 0.2) & (d < 2.5))[::7][:60]
    small = type(pl)(pl.origin, pl.normal, px[near].reshape(-1, 1, 3), pl.labels.reshape(-1)[near].reshape(-1, 1),
                     pl.axis, pl.index)
    rep = check_vjp(lambda x: slice_occupancy(x, template_small.F, small, occ)[0],
                    lambda x, G: slice_occupancy(x, template_small.F, small, occ)[1](G), Vw,
                    rel_step=1e-7, taylor_rel_step=1e-4, full=False, n_directions=3)
    rep.raise_if_failed()
    with pytest.raises(ValueError, match="G: expected shape"):
        vjp(np.ones(3))


def test_bad_plane():
    V, F = _meshes.tetrahedron()
    with pytest.raises(ValueError, match="normal: expected a non-zero vector"):
        plane_section(V, F, [0, 0, 0], [0, 0, 0])
