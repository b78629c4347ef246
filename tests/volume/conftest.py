import numpy as np
import pytest


@pytest.fixture(scope="session")
def shell():
    """The analytic shell's surface, its tetrahedral mesh (1.5 mm, one gmsh thread) and its coordinates."""
    pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")
    from meshrecon.volume import CanonicalFrame, tetrahedralize, ventricular_coordinates
    from meshrecon.volume.phantom import SHELL

    V, F, tags = SHELL.surface(1.5)
    mesh = tetrahedralize(V, F, tags, 1.5, threads=1)
    coords = ventricular_coordinates(mesh, CanonicalFrame(np.eye(3), 1.0, np.zeros(3)))
    return V, F, mesh, coords
