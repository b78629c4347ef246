"""A label volume in memory: the values it holds, its masks."""


import numpy as np
import pytest

from meshrecon.io.volumes import read_labels, write_labels


@pytest.fixture
def labels(rng):
    L = rng.integers(0, 4, size=(12, 10, 6))
    L[L == 3] = 4  # values 0, 1, 2, 4
    return L


def test_mask_lists_the_values_present(tmp_path, labels):
    p = tmp_path / "lab.nii.gz"
    write_labels(p, labels, np.eye(4))
    v = read_labels(p)
    assert v.mask(2).sum() == np.sum(labels == 2)
    with pytest.raises(ValueError, match=r"lab.nii.gz: label value 3 not present; values found: 0, 1, 2, 4"):
        v.mask(3)
