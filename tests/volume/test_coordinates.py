"""Ventricular coordinates: the transmural coordinate and the helix angle against the analytic shell."""

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.volume import FACET_TAGS, helix_angles, ldrb_fibres  # noqa: E402
from meshrecon.volume.phantom import SHELL  # noqa: E402


def test_transmural_coordinate_and_helix_angle_against_the_analytic_shell(shell):
    """The confocal spheroidal shell's exact transmural field (see meshrecon.volume.phantom): measured
    RMS 0.0021 (the issue's floor 0.02); the rule's helix angle (60 to -60 degrees) against
    the exact local frames, away from the base and the apex: 1.04 degrees RMS (the issue's floor 3)."""
    _, _, mesh, c = shell
    err = c.transmural - SHELL.transmural(mesh.X)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 0.0025 and np.abs(err).max() < 0.025, (rms, np.abs(err).max())  # measured 0.0021, 0.0201
    assert c.transmural.min() == 0.0 and c.transmural.max() == 1.0
    fib = ldrb_fibres(c.grad_transmural, c.grad_apicobasal, c.transmural[mesh.T].mean(axis=1))
    C = mesh.X[mesh.T].mean(axis=1)
    e_c, e_l, e_t = SHELL.local_frames(C)
    p = SHELL.transmural(C)
    want = 60.0 * (1 - p) - 60.0 * p
    got = helix_angles(fib.f, e_c, e_l)
    away = (C[:, 2] < -5.0) & (np.hypot(C[:, 0], C[:, 1]) > 5.0)
    e = (got - want + 90.0) % 180.0 - 90.0
    helix_rms = float(np.sqrt(np.mean(e[away] ** 2)))
    assert helix_rms < 1.2, helix_rms  # measured 1.04
    # apicobasal: 0 at the apex, 1 on the base, rising from the apex to the base at every depth
    assert c.apicobasal[c.apex_nodes].max() == 0.0 and c.apicobasal[mesh.facet_nodes(FACET_TAGS["base"])].min() == 1.0
    # the normalised height: 0 at the epicardial apex, 1 on the base plane, linear in z between
    np.testing.assert_allclose(c.height, 1.0 - mesh.X[:, 2] / mesh.X[:, 2].min(), atol=1e-12)
    bins = np.digitize(mesh.X[:, 2], np.linspace(mesh.X[:, 2].min(), 0.0, 11))
    means = [c.apicobasal[bins == b].mean() for b in np.unique(bins)]
    assert np.all(np.diff(means) > 0), means
