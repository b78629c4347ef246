import pytest

from meshrecon.fitting.precompute import template_precompute


@pytest.fixture(scope="module")
def pre(template_small):
    """The small template's precompute with 16 modes."""
    return template_precompute(template_small, 16)


@pytest.fixture(scope="module")
def deformed(template_small):
    import _meshes

    return _meshes.deformed_template(template_small, amplitude=1.0)
