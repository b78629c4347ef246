import pytest


@pytest.fixture
def mesh(template_small):
    return template_small.V, template_small.F
