import pytest

import _meshes


@pytest.fixture(scope="module")
def layer(template_2000):
    """3 000 query points round a dipole layer on the 2 000-face template."""
    return _meshes.dipole_layer(template_2000, 3000)
