"""LDRB fibres: orthonormal frames that follow the prescribed angles."""

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.volume import helix_angles, ldrb_fibres, local_frames  # noqa: E402


def test_the_fibre_frames_are_orthonormal_and_follow_the_angles(rng):
    g_phi, g_psi = rng.standard_normal((50, 3)), rng.standard_normal((50, 3))
    p = rng.uniform(0, 1, 50)
    fib = ldrb_fibres(g_phi, g_psi, p, 60.0, -60.0, 20.0, -10.0)
    for a, b in ((fib.f, fib.s), (fib.f, fib.n), (fib.s, fib.n)):
        np.testing.assert_allclose(np.sum(a * b, axis=1), 0.0, atol=1e-12)
    for v in (fib.f, fib.s, fib.n):
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", np.cross(fib.f, fib.s), fib.n), 1.0, atol=1e-12)  # right-handed
    e_c, e_l, e_t = local_frames(g_phi, g_psi)
    np.testing.assert_allclose(helix_angles(fib.f, e_c, e_l), 60.0 - 120.0 * p, atol=1e-9)
    sheet = np.degrees(np.arctan2(np.sum(fib.s * np.cross(fib.f, e_t), axis=1), np.sum(fib.s * e_t, axis=1)))
    np.testing.assert_allclose(sheet, 20.0 - 30.0 * p, atol=1e-9)
    with pytest.raises(ValueError, match="--alpha-endo: expected an angle in degrees within -90..90, got 120"):
        ldrb_fibres(g_phi, g_psi, p, alpha_endo=120.0)
    # at the pole, where grad psi is transmural, the long axis gives the longitudinal direction
    e_c, e_l, e_t = local_frames(np.array([[0.0, 0.0, -1.0]]), np.array([[0.0, 0.0, 2.0]]), long_axis=[0, 0, 1.0])
    assert abs(e_l[0] @ e_t[0]) < 1e-12 and np.isclose(np.linalg.norm(e_l[0]), 1.0)
