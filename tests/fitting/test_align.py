import numpy as np
import pytest

from meshrecon.fitting.align import anatomical_frame, initial_pose
from meshrecon.ghd import GHDParams, ghd_vertices
from meshrecon.ghd.harmonics import harmonic_basis
from meshrecon.io.volumes import LabelVolume
from meshrecon.lv.phantoms import dense_stack, end_diastole, sax_stack
from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix


@pytest.mark.parametrize("kind", ["sax", "dense"])
def test_frame_recovers_axis_sense_and_septum(kind):
    ed = end_diastole()
    vol = sax_stack(ed) if kind == "sax" else dense_stack(ed, spacing=(2.0, 2.0, 2.0))
    fr = anatomical_frame([vol], myo=2, cavity=1, rv=3)
    assert fr.long_axis @ ed.long_axis > 0.99
    assert fr.septal @ ed.septal > 0.95
    base = (fr.base_centre - ed.centre) @ ed.long_axis
    assert -10 < base < 2


@pytest.mark.parametrize("angle", [0.0, 1.3, 2.8])
def test_any_orientation_including_flipped_axes(angle):
    R = rotation_matrix(quaternion_from_axis_angle([0.2, 1.0, -0.4], angle))
    ed = end_diastole(rotation=R, centre=np.array([-50.0, 30.0, 100.0]))
    sax = sax_stack(ed, n_slices=6, slice_spacing=12.0)
    A = sax.affine.copy()
    A[:3, 0] *= -1  # flipped voxel axis, negative determinant
    A[:3, 3] -= A[:3, 0] * (sax.shape[0] - 1)
    flipped = LabelVolume(sax.labels[::-1].copy(), A)
    fr = anatomical_frame([flipped], myo=2, cavity=1, rv=3)
    assert fr.long_axis @ ed.long_axis > 0.99 and fr.septal @ ed.septal > 0.95


def test_without_rv_or_cavity_notes_say_so():
    ed = end_diastole()
    vol = sax_stack(ed)
    fr = anatomical_frame([vol], myo=2)
    assert fr.long_axis @ ed.long_axis > 0.98
    assert any("arbitrary" in n for n in fr.notes)


def test_initial_pose_puts_the_template_on_the_labels(template_small):
    ed = end_diastole()
    vol = sax_stack(ed)
    fr = anatomical_frame([vol], myo=2, cavity=1, rv=3)
    q, s, t = initial_pose(template_small, fr)
    basis = harmonic_basis(template_small.V, template_small.F, n_modes=4)
    V = ghd_vertices(basis, GHDParams(np.zeros((4, 3)), q, s, t))
    X = ed.to_local(V)
    assert 0.8 < s < 1.0  # the phantom is a little smaller than the template
    assert abs(X[:, 2].max()) < 8.0  # base near the base plane
    assert np.abs(X[:, :2].mean(axis=0)).max() < 3.0  # centred on the axis


def test_too_few_voxels():
    vol = LabelVolume(np.zeros((5, 5, 5), int), np.eye(4))
    vol.labels[2, 2, 2] = 2
    with pytest.raises(ValueError, match="too few"):
        anatomical_frame([vol], myo=2)


def test_a_crescent_keeps_its_circle_centre():
    from meshrecon.fitting.align import slice_ring

    e1, e2 = np.eye(3)[0], np.eye(3)[1]
    rng = np.random.default_rng(0)
    phi = rng.uniform(-0.6 * np.pi, 0.6 * np.pi, 800)  # 216 degrees of wall: what a tilted base leaves
    r = rng.uniform(25.0, 33.0, 800)
    wall = np.stack([10 + r * np.cos(phi), -4 + r * np.sin(phi), np.full(800, 7.0)], axis=1)
    c = slice_ring(wall, wall, e1, e2)[0]
    assert np.linalg.norm(c[:2] - [10.0, -4.0]) < 1.5 and c[2] == pytest.approx(7.0)  # Kasa: 0.8 here
    assert np.linalg.norm(wall.mean(axis=0)[:2] - [10.0, -4.0]) > 8  # where the centroid would put it
    strip = np.stack([np.linspace(0, 40, 50), np.zeros(50), np.zeros(50)], axis=1)  # no circle: the centroid
    np.testing.assert_allclose(slice_ring(strip, strip, e1, e2)[0], strip.mean(axis=0))


def test_ring_coverage_tells_rings_crescents_and_slivers_apart():
    from meshrecon.fitting.align import RING_MIN_COVERAGE, slice_ring, trusted_rings

    e1, e2 = np.eye(3)[0], np.eye(3)[1]
    rng = np.random.default_rng(1)

    def arc(lo, hi, n, r0=25.0, r1=33.0):
        phi, r = rng.uniform(lo, hi, n), rng.uniform(r0, r1, n)
        return np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros(n)], axis=1)

    ring, crescent = arc(-np.pi, np.pi, 1500), arc(-0.6 * np.pi, 0.6 * np.pi, 900)
    c, cov = slice_ring(ring, ring, e1, e2)
    assert cov == 1.0 and np.linalg.norm(c) < 0.5
    c, cov = slice_ring(crescent, crescent, e1, e2)
    assert 0.55 <= cov <= 0.7 and np.linalg.norm(c) < 1.5  # 216 degrees: 14-15 of 24 sectors
    sliver = arc(0.0, 0.25, 40, 28.0, 31.0)  # the wall's last few pixels at the base's edge
    _, cov_sliver = slice_ring(sliver, sliver, e1, e2)
    assert slice_ring(sliver[:5], sliver[:5], e1, e2)[1] == 0.0  # too few pixels: no circle
    ok = trusted_rings([1.0, 1.0, cov, cov_sliver], [1500, 1400, 900, 40])
    assert ok.tolist() == [True, True, True, False]  # 40 pixels: under a quarter of the median
    assert trusted_rings([RING_MIN_COVERAGE - 0.01], [1000]).tolist() == [False]
    assert trusted_rings([], []).size == 0


def test_a_tilted_base_does_not_lean_the_long_axis():
    from meshrecon.lv.phantoms import realistic_case

    # the basal slices of these stacks are crescents (15-30 degree bases); through centroids the
    # axis leaned 6.7 and 6.2 degrees (seeds 0 and 5), through the circles' centres 2.8 and 1.2
    for seed in (0, 5):
        case = realistic_case(seed)
        f = anatomical_frame([case["sax"]], 2, 1, 3)
        cos = abs(f.long_axis @ case["phantom"].long_axis)
        assert np.degrees(np.arccos(min(1.0, cos))) < 3.5


def test_a_stack_reaching_above_a_tilted_base_keeps_the_apex_at_the_apex():
    from meshrecon.lv.phantoms import realistic_case

    # its top slices hold a little wall and no cavity: "the myocardium reaches beyond the cavity"
    # there too, which alone took the base for the apex; the apical cap lies near the axis
    case = realistic_case(3, sax_above_mm=16.0)
    f = anatomical_frame([case["sax"]], 2, 1, 3)
    assert f.long_axis @ case["phantom"].long_axis > 0.99
