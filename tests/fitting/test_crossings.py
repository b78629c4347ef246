"""Slice offsets from plane crossings, on a real patient's own planes: aligned, and with known whole-pixel shifts."""

import numpy as np
import pytest

from meshrecon.dvs.sampling import sample_labels
from meshrecon.fitting.crossings import crossing_lines, crossing_shifts
from meshrecon.fitting.misregistration import random_slice_shifts, shift_slices
from meshrecon.fitting.shifts import slice_axes
from meshrecon.io.volumes import read_labels

from _real import REAL


@pytest.fixture(scope="module")
def patient():
    return [read_labels(REAL / "bivme_patient1" / "F24_sax6_lax5" / f"input{i}.nii.gz") for i in range(6)]


def _estimate(vols):
    samples = sample_labels(vols, 2)
    sl = samples.slices
    axes = slice_axes(vols, sl)
    stack = np.array([i == 0 for i, _, _ in sl])
    return sl, axes, crossing_shifts(vols, sl, axes, stack, ~stack, (2, 1))


def _truth(sl, axes, true):
    return np.array([[true[k] @ axes[s, 0], true[k] @ axes[s, 1]] if i == 0 else [0.0, 0.0]
                     for s, (i, _, k) in enumerate(sl)])


def test_an_aligned_real_stack_reads_no_shift(patient):
    sl, axes, cs = _estimate(patient)
    stack = np.array([i == 0 for i, _, _ in sl])
    assert cs.observed[stack].all() and cs.lines[stack].min() >= 3  # every slice crossed by 3-4 long-axis planes
    rms = np.sqrt(np.mean(np.sum(cs.shifts[stack] ** 2, axis=1)))
    assert rms < 0.35, rms  # 0.31 mm: a quarter of the 1.4 mm pixel
    assert cs.noise_mm < 0.3, cs.noise_mm
    assert not cs.shifts[~stack].any()  # the long-axis planes are the reference


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_known_shifts_are_recovered_with_their_sign(patient, seed):
    true = random_slice_shifts(patient[0], 2.0, seed)
    vols = [shift_slices(patient[0], true)] + patient[1:]
    sl, axes, cs = _estimate(vols)
    stack = np.array([i == 0 for i, _, _ in sl])
    err = cs.shifts[stack] - _truth(sl, axes, true)[stack]
    rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    assert rms < 0.4, rms  # 0.33-0.35 mm; the shifts applied are 1.4-2.1 mm RMS
    size = np.sqrt(np.mean(np.sum(_truth(sl, axes, true)[stack] ** 2, axis=1)))
    assert size > 1.0


def test_each_line_measures_the_shift_along_its_direction(patient):
    # about 3 mm along the image's first axis, in whole pixels
    d = {2: patient[0].affine[:3, 0] * np.round(3.0 / np.linalg.norm(patient[0].affine[:3, 0]))}
    vols = [shift_slices(patient[0], d)] + patient[1:]
    samples = sample_labels(vols, 2)
    sl = samples.slices
    stack = np.array([i == 0 for i, _, _ in sl])
    lines = [ln for ln in crossing_lines(vols, sl, stack, ~stack, (2, 1)) if sl[ln.slice][2] == 2]
    assert len(lines) >= 3
    for ln in lines:
        assert ln.delta == pytest.approx(float(ln.u @ d[2]), abs=0.5)
