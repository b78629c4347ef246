"""The analytic confocal shell: its exact transmural coordinate and local frames, its tagged boundary."""

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.geometry.topology import mesh_report  # noqa: E402
from meshrecon.volume import FACET_TAGS  # noqa: E402
from meshrecon.volume.phantom import SHELL  # noqa: E402


def test_the_transmural_coordinate_is_0_on_the_endocardium_and_1_on_the_epicardium(rng):
    t = np.linspace(0.2, 2.8, 9)
    endo = np.column_stack([SHELL.a_endo * np.sin(t), np.zeros_like(t), -SHELL.c_endo * np.cos(t)])
    np.testing.assert_allclose(SHELL.transmural(endo), 0.0, atol=1e-9)
    c_epi = np.sqrt(SHELL.a_epi**2 + SHELL.c_endo**2 - SHELL.a_endo**2)  # confocal: the same focal distance
    epi = np.column_stack([SHELL.a_epi * np.sin(t), np.zeros_like(t), -c_epi * np.cos(t)])
    np.testing.assert_allclose(SHELL.transmural(epi), 1.0, atol=1e-9)
    mid = 0.5 * (endo + epi)
    assert np.all((SHELL.transmural(mid) > 0) & (SHELL.transmural(mid) < 1))


def test_the_local_frames_are_orthonormal(rng):
    X = rng.normal(0, 15, (50, 3)) + [10.0, 0.0, -20.0]
    e_c, e_l, e_t = SHELL.local_frames(X)
    for a, b in ((e_c, e_l), (e_c, e_t), (e_l, e_t)):
        np.testing.assert_allclose(np.sum(a * b, axis=1), 0.0, atol=1e-9)
    for e in (e_c, e_l, e_t):
        np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-9)


def test_the_boundary_is_closed_and_tagged():
    V, F, tags = SHELL.surface(3.0)
    r = mesh_report(V, F)
    assert r.watertight and r.genus == 0 and r.signed_volume > 0
    assert set(np.unique(tags)) == set(FACET_TAGS.values()) and tags.shape == (F.shape[0],)
