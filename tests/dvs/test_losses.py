import numpy as np
import pytest

import _meshes
from meshrecon.dvs.losses import bce_loss, dvs_loss, slice_dice_loss, soft_dice_loss
from meshrecon.dvs.occupancy import FaceQuadrature, SignedDistance, SoftOccupancy, VertexQuadrature, WindingNumber
from meshrecon.dvs.sampling import sample_labels
from meshrecon.testing import check_gradient


@pytest.fixture
def data(rng):
    o = rng.uniform(0.05, 0.95, 40)
    y = (rng.random(40) > 0.5).astype(float)
    w = rng.uniform(0.5, 2.0, 40)
    s = rng.integers(0, 4, 40)
    return o, y, w, s


def test_dice_values():
    y = np.array([1.0, 1.0, 0.0, 0.0])
    assert soft_dice_loss(y, y)[0] == pytest.approx(0.0)
    assert soft_dice_loss(1 - y, y)[0] == pytest.approx(1.0)
    assert soft_dice_loss(np.array([1.0, 0.0, 0.0, 0.0]), y)[0] == pytest.approx(1 - 2 / 3)


@pytest.mark.parametrize("name", ["dice", "bce", "slice_dice"])
def test_loss_gradients(name, data):
    o, y, w, s = data
    fn = {
        "dice": lambda x: soft_dice_loss(x, y, w),
        "bce": lambda x: bce_loss(x, y, w),
        "slice_dice": lambda x: slice_dice_loss(x, y, s, w),
    }[name]
    rep = check_gradient(fn, o, full=True)
    rep.raise_if_failed()


def test_slice_dice_is_the_mean_of_slice_dices(data):
    o, y, w, s = data
    per = [soft_dice_loss(o[s == k], y[s == k], w[s == k])[0] for k in np.unique(s) if y[s == k].any()]
    assert slice_dice_loss(o, y, s, w)[0] == pytest.approx(np.mean(per))


def test_loss_errors(data):
    o, y, w, s = data
    with pytest.raises(ValueError, match="at least one positive"):
        soft_dice_loss(o, np.zeros_like(o))
    with pytest.raises(ValueError, match="at least one occupancy"):
        soft_dice_loss(np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="non-negative"):
        bce_loss(o, y, -w)
    with pytest.raises(ValueError, match=r"y: expected shape \(40\)"):
        bce_loss(o, y[:3])
    with pytest.raises(ValueError, match="slice_ids"):
        slice_dice_loss(o, y, s.astype(float))
    with pytest.raises(ValueError, match="no slice has a positive"):
        slice_dice_loss(o, np.zeros_like(o), s)


@pytest.fixture(scope="module")
def dvs_case(template_small, lv_phantom):
    vols, Vw = lv_phantom
    samples = sample_labels(vols, target=2, margin_mm=3.0, max_points=500, seed=1)
    # a mesh close to, but not at, the truth
    Vd, F = _meshes.deformed_template(template_small, amplitude=1.0)
    from meshrecon.ghd.rotation import quaternion_from_axis_angle, rotation_matrix

    R = rotation_matrix(quaternion_from_axis_angle([1.0, 0.4, 0.2], 0.5))
    return Vd @ R.T + np.array([12.5, -29.0, 54.0]), F, samples


OCCUPANCIES = [
    SoftOccupancy(VertexQuadrature(method="dense"), beta=6.0),
    SoftOccupancy(VertexQuadrature(method="fmm", eps=1e-12), beta=6.0),
    SoftOccupancy(FaceQuadrature(method="dense"), beta=6.0, kind="sigmoid"),
    SoftOccupancy(FaceQuadrature(method="fmm", eps=1e-12), beta=6.0, kind="sigmoid"),
    SoftOccupancy(VertexQuadrature(method="compiled"), beta=6.0, kind="sigmoid"),
    SoftOccupancy(FaceQuadrature(method="compiled"), beta=6.0),
    SignedDistance(tau=2.0),
]


@pytest.mark.parametrize("occ", OCCUPANCIES, ids=lambda o: repr(o)[:60])
@pytest.mark.parametrize("loss", ["dice", "bce", "slice_dice"])
def test_dvs_loss_gradient_to_vertices(occ, loss, dvs_case):
    V, F, samples = dvs_case
    fmm = "fmm" in repr(occ)
    # step 3e-7 of the scale: at 1e-7 the rounding of the bce value (0.13) reads as 1.3e-6 in one direction
    # (the float64 dense sum as well as the compiled one; the Taylor slopes are 2.00 either way)
    rep = check_gradient(lambda x: dvs_loss(x, F, samples, occ, loss), V, rel_step=3e-7, taylor_rel_step=1e-4,
                         full=False, n_directions=2 if fmm else 4)
    rep.raise_if_failed()
    assert rep.max_rel_error <= 1e-6


def test_dvs_loss_with_winding_number_has_zero_gradient_and_empty_set(dvs_case):
    V, F, samples = dvs_case
    value, dV = dvs_loss(V, F, samples, WindingNumber())
    assert 0 < value < 1 and not np.any(dV)
    with pytest.raises(ValueError, match="loss"):
        dvs_loss(V, F, samples, WindingNumber(), loss="l2")
    with pytest.raises(ValueError, match="empty"):
        dvs_loss(V, F, samples.subset(np.zeros(samples.n_points, bool)), WindingNumber())


def test_bce_gradient_in_the_clipping_branch():
    """Occupancies beyond [clip, 1 - clip] are clipped: value constant there, gradient zero."""
    from meshrecon.testing import check_gradient

    o = np.array([1e-9, 0.3, 0.7, 1.0 - 1e-9, 0.5])
    y = np.array([0.0, 1.0, 0.0, 1.0, 1.0])
    v, g = bce_loss(o, y, clip=1e-6)
    assert g[0] == 0.0 and g[3] == 0.0 and np.all(g[1:3] != 0)
    eps = 1e-10  # moving a clipped occupancy (inside its clipped range) leaves the value unchanged
    assert bce_loss(o + [eps, 0, 0, -eps, 0], y, clip=1e-6)[0] == v
    inner = np.array([1, 2, 4])
    rep = check_gradient(lambda x: (lambda r: (r[0], r[1][inner]))(bce_loss(np.r_[o[0], x[:2], o[3], x[2]], y, clip=1e-6)),
                         o[inner], name="bce/unclipped", rel_step=1e-6, full=True)
    rep.raise_if_failed()
