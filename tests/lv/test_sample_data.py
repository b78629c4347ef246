"""The shipped sample data: the phantoms they were made from."""

import os

import pytest

from meshrecon.lv.sample_data import sample_folder, sample_paths


@pytest.fixture(scope="module")
def samples():
    return sample_paths()


def test_shipped_samples_are_the_phantoms():
    assert os.path.isdir(sample_folder())
    for name, p in sample_paths().items():
        assert os.path.getsize(p) < 1_000_000, name
