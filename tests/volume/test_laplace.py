"""The finite-element Laplace solver: second-order convergence on an analytic problem."""

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.volume import element_gradients, solve_laplace  # noqa: E402


def _cube(n):
    from skfem import MeshTet

    g = np.linspace(0.0, 1.0, n + 1)
    m = MeshTet.init_tensor(g, g, g)
    return m.p.T.copy(), m.t.T.copy(), m.boundary_nodes()


def test_the_laplace_solver_converges_at_second_order():
    """-lap u = 3 pi^2 u with u = sin(pi x) sin(pi y) sin(pi z), zero on the cube's boundary: the nodal
    error falls as h^2 (measured rates 1.85 then 1.93 per halving, 8 to 32 cells a side)."""
    errors = []
    for n in (8, 16, 32):
        X, T, bnd = _cube(n)
        exact = np.prod(np.sin(np.pi * X), axis=1)
        u = solve_laplace(X, T, {0.0: bnd}, rhs=lambda x, y, z: 3 * np.pi**2 * np.sin(np.pi * x) * np.sin(np.pi * y)
                          * np.sin(np.pi * z))
        errors.append(float(np.sqrt(np.mean((u - exact) ** 2))))
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert rates[0] > 1.83 and rates[1] > 1.91, (errors, rates)
    # a linear field is exact, and its element gradients too
    X, T, bnd = _cube(4)
    lin = X @ [1.0, -2.0, 0.5] + 3.0
    u = solve_laplace(X, T, [(bnd, lin[bnd])])
    np.testing.assert_allclose(u, lin, atol=1e-8)
    np.testing.assert_allclose(element_gradients(X, T, u), np.tile([1.0, -2.0, 0.5], (T.shape[0], 1)), atol=1e-7)
