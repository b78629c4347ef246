import numpy as np
import pytest

from meshrecon.io.volumes import LabelVolume
from meshrecon.dvs.sampling import FAR_SHARE, NEAR_MM, _allocate, sample_labels, slice_axis


def test_positives_are_the_target_voxel_centres(lv_phantom):
    vols, _ = lv_phantom
    s = sample_labels(vols, target=2, margin_mm=5.0)
    n_myo = sum(int((v.labels == 2).sum()) for v in vols)
    assert s.n_positive == n_myo
    ref = np.concatenate([v.voxel_centres(v.labels == 2) for v in vols])
    got = s.points[s.labels > 0.5]
    assert {tuple(np.round(p, 9)) for p in got} == {tuple(np.round(p, 9)) for p in ref}
    assert np.all(s.weights == 1.0) and s.summary()["points"] == s.n_points


def test_negatives_lie_within_the_margin_and_include_other_labels(lv_phantom):
    vols, _ = lv_phantom
    s = sample_labels(vols, target=2, margin_mm=5.0)
    pos = s.points[s.labels > 0.5]
    lo, hi = pos.min(0) - 5.0, pos.max(0) + 5.0
    neg = s.points[s.labels < 0.5]
    assert np.all((neg >= lo - 1e-9) & (neg <= hi + 1e-9))
    cavity = sum(int((v.labels == 1).sum()) for v in vols)
    assert s.n_negative > cavity  # cavity voxels (inside the bounding box) plus background
    wide = sample_labels(vols, target=2, margin_mm=20.0)
    assert wide.n_negative > s.n_negative


def test_slices_and_sources(lv_phantom):
    vols, _ = lv_phantom
    s = sample_labels(vols, target=[2])
    sax, lax = vols
    assert s.n_slices == sax.shape[2] + 1
    assert s.slices[-1] == (1, 2, 0) and s.sources == ("labels[0]", "labels[1]")  # same names made unique
    assert set(np.unique(s.source_ids)) == {0, 1}
    # every point of a slice lies on that slice's plane
    for k in np.unique(s.slice_ids[s.source_ids == 0]):
        pts = s.points[s.slice_ids == k]
        ijk = sax.world_to_voxel(pts)
        np.testing.assert_allclose(ijk[:, 2], s.slices[k][2], atol=1e-9)


def test_ignore_labels(lv_phantom):
    vols, _ = lv_phantom
    s = sample_labels(vols, target=2, ignore=[1])
    cav = np.concatenate([v.voxel_centres(v.labels == 1) for v in vols])
    keys = {tuple(np.round(p, 9)) for p in s.points}
    assert not any(tuple(np.round(p, 9)) in keys for p in cav[:50])


def test_subsampling_is_seeded_and_reweighted(lv_phantom):
    vols, _ = lv_phantom
    full = sample_labels(vols, target=2)
    a = sample_labels(vols, target=2, max_points=2000, seed=3)
    b = sample_labels(vols, target=2, max_points=2000, seed=3)
    c = sample_labels(vols, target=2, max_points=2000, seed=4)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points, c.points)
    assert a.n_points == 2000
    np.testing.assert_allclose(np.sum(a.weights * a.labels), full.n_positive)
    np.testing.assert_allclose(np.sum(a.weights), full.n_points)
    d = sample_labels(vols, target=2, max_points=2000, positive_fraction=0.5)
    assert d.n_positive == 1000


def test_subsampling_favours_the_negatives_near_the_positives(lv_phantom):
    vols, _ = lv_phantom
    full = sample_labels(vols, target=2)
    P, y = full.points, full.labels > 0.5
    assert not np.any(full.near[y])  # only negatives are near or far
    pick = np.random.default_rng(0).choice(np.flatnonzero(~y), 400, replace=False)
    brute = np.array([np.min(np.linalg.norm(P[y] - p, axis=1)) <= NEAR_MM * (1 + 1e-9) for p in P[pick]])
    np.testing.assert_array_equal(full.near[pick], brute)
    assert 0 < brute.sum() < brute.size
    a = full.subsample(2000, seed=1, positive_fraction=0.5)
    near, far = a.near & (a.labels < 0.5), ~a.near & (a.labels < 0.5)
    assert a.n_positive == 1000 and near.sum() == round(1000 * (1 - FAR_SHARE)) and far.sum() == 1000 - near.sum()
    # each stratum's weights add up to its size in the full set: sums still estimate the whole
    for mine, theirs in ((near, full.near), (far, ~full.near & (full.labels < 0.5))):
        assert np.sum(a.weights[mine]) == pytest.approx(theirs.sum())
    assert np.sum(a.weights) == pytest.approx(full.n_points)


@pytest.mark.parametrize("sizes, shares, budget, expected", [
    ([5000, 3000, 9000], [0.5, 1 / 3, 1 / 6], 2000, [1000, 667, 333]),
    ([100, 3000, 9000], [0.5, 1 / 3, 1 / 6], 2000, [100, 1267, 633]),  # a short stratum passes its share on
    ([100, 50, 9], [0.5, 1 / 3, 1 / 6], 2000, [100, 50, 9]),  # fewer points than the budget: all of them
    ([0, 3000, 9000], [0.5, 0.3, 0.2], 2001, [0, 1201, 800]),
])
def test_allocation_by_strata(sizes, shares, budget, expected):
    assert _allocate(sizes, shares, budget) == expected


def test_slice_axis_rules():
    A = np.diag([1.0, 1.0, 8.0, 1.0])
    assert slice_axis(LabelVolume(np.zeros((4, 4, 3), int), A)) == 2
    assert slice_axis(LabelVolume(np.zeros((4, 1, 3), int), A)) == 1
    assert slice_axis(LabelVolume(np.zeros((4, 4, 4), int), np.diag([9.0, 1.0, 1.0, 1.0]))) == 0


def test_sampling_refuses_absent_labels_volumes_that_do_not_overlap_and_no_volume(lv_phantom):
    vols, _ = lv_phantom
    with pytest.raises(ValueError, match=r"target: label value\(s\) 7 not present in any input; values found: .*: 0, 1, 2"):
        sample_labels(vols, target=7)
    A = vols[1].affine.copy()
    A[:3, 3] += 1000.0
    shifted = LabelVolume(vols[1].labels, A)
    with pytest.raises(ValueError, match="do not overlap in world space"):
        sample_labels([vols[0], shifted], target=2)
    with pytest.raises(ValueError, match="at least one label volume"):
        sample_labels([], target=2)
    with pytest.raises(TypeError, match="LabelVolume"):
        sample_labels([np.zeros((3, 3, 3))], target=2)
    with pytest.raises(ValueError, match="also targets"):
        sample_labels(vols, target=2, ignore=[2])
    with pytest.raises(TypeError, match="integers"):
        sample_labels(vols, target=1.5)
    with pytest.raises(ValueError, match="positive_fraction"):
        sample_labels(vols, target=2, max_points=100, positive_fraction=1.5)
    with pytest.raises(ValueError, match="margin_mm"):
        sample_labels(vols, target=2, margin_mm=-1.0)


def test_one_rule_tells_a_stack_of_planes_from_a_dense_volume(ed):
    """Planes two pixels or more apart are separate images (a stack, or one plane); closer ones a dense volume.
    Capacity, alignment, the shifts and the base plane all ask :func:`sparse_planes` / :func:`is_stack`."""
    from meshrecon.dvs.sampling import in_plane_pixel, is_stack, slice_step, sparse_planes
    from meshrecon.fitting.capacity import is_dense
    from meshrecon.lv.phantoms import dense_stack, lax_slice, sax_stack

    sax, lax, dense = sax_stack(ed, n_slices=5), lax_slice(ed, "4ch"), dense_stack(ed, spacing=(1.25, 1.25, 2.0))
    assert slice_step(sax) == pytest.approx(16.0) and in_plane_pixel(sax) == pytest.approx(1.5)
    assert sparse_planes(sax) and is_stack(sax) and not is_dense(sax)
    assert sparse_planes(lax) and not is_stack(lax) and not is_dense(lax)  # one plane: separate, not a stack
    assert not sparse_planes(dense) and not is_stack(dense) and is_dense(dense)
    two = sax_stack(ed, n_slices=2)
    assert not is_stack(two) and is_stack(two, min_slices=2)
