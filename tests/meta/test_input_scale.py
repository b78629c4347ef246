"""Cause D of the hostile trial: cost follows the labelled voxels, not the field of view."""

import tracemalloc

import numpy as np

from meshrecon.fitting.align import anatomical_frame
from meshrecon.fitting import FitOptions
from meshrecon.fitting.inputs import check_inputs
from meshrecon.io.volumes import LabelVolume, read_labels
from meshrecon.dvs.sampling import sample_labels

from _cli import SAMPLES


def _embedded(pad):
    """The 5-slice sample inside a field of view ``pad`` times larger in-plane (same world position)."""
    v = read_labels(SAMPLES["ed_sax"])
    n0, n1, n2 = v.shape
    big = np.zeros((n0 * pad, n1 * pad, n2), np.uint8)
    o = (pad // 2) * n0, (pad // 2) * n1
    big[o[0] : o[0] + n0, o[1] : o[1] + n1] = v.labels
    A = v.affine.copy()
    A[:3, 3] -= A[:3, 0] * o[0] + A[:3, 1] * o[1]
    return v, LabelVolume(big, A, path="big.nii.gz")


def _peak_mib(fn):
    tracemalloc.start()
    try:
        fn()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


def test_sampling_and_checks_cost_the_labelled_region_not_the_grid():
    _, small = _embedded(3)  # 240 x 240 x 5: the margin box fits inside
    _, big = _embedded(12)  # 960 x 960 x 5: 4.6 M voxels, 4.4 MiB of labels
    assert big.labels.size > 15 * small.labels.size
    a = sample_labels([small], 2, margin_mm=10.0)
    b = sample_labels([big], 2, margin_mm=10.0)
    np.testing.assert_allclose(a.points, b.points, atol=1e-9)  # the same points, in the same order
    np.testing.assert_array_equal(a.labels, b.labels)
    opts = FitOptions(myo=2, cavity=1, rv=3)

    def work(v):
        return lambda: (sample_labels([v], 2, margin_mm=10.0), anatomical_frame([v], 2, 1, 3), check_inputs([v], opts))

    small_mib, big_mib = _peak_mib(work(small)), _peak_mib(work(big))
    # a grid-sized float copy would be 4.6 M x 24 bytes = 105 MiB; the slab-wise passes stay small
    assert big_mib < small_mib + 40, (small_mib, big_mib)
    np.testing.assert_allclose(anatomical_frame([big], 2, 1, 3).long_axis, anatomical_frame([small], 2, 1, 3).long_axis,
                               atol=1e-12)


def test_values_of_a_large_grid_by_histogram():
    _, big = _embedded(6)
    np.testing.assert_array_equal(big.values, np.unique(big.labels))
    signed = LabelVolume(big.labels.astype(np.int16) - 1, big.affine)
    np.testing.assert_array_equal(signed.values, np.unique(signed.labels))
