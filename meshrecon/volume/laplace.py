"""Laplace problems on tetrahedra: P1 finite elements (scikit-fem), Dirichlet values on node sets.

``-div grad u = f`` in the myocardium, ``u`` given on some boundary nodes, zero normal flux on the
rest (the natural condition of the weak form). scikit-fem assembles the stiffness matrix (and the
load of a manufactured right-hand side); the condensed system is symmetric positive definite and
solved by conjugate gradients with a diagonal preconditioner to a relative residual of 1e-10
(a sparse direct solve gives the same to 1e-9 and is slower from some 20 000 nodes).
"""

from __future__ import annotations

import numpy as np

__all__ = ["stiffness", "solve_laplace", "element_gradients"]


def _basis(X, T):
    from skfem import Basis, ElementTetP1, MeshTet

    return Basis(MeshTet(np.ascontiguousarray(np.asarray(X, float).T), np.ascontiguousarray(np.asarray(T).T)),
                 ElementTetP1())


def stiffness(X, T):
    """The P1 stiffness matrix ``K_ij = int grad phi_i . grad phi_j`` (scipy CSR, ``(n, n)``)."""
    from skfem.models.poisson import laplace

    return laplace.assemble(_basis(X, T)).tocsr()


def solve_laplace(X, T, fixed: dict, rhs=None, K=None, rtol: float = 1e-10) -> np.ndarray:
    """Nodal solution of ``-lap u = rhs`` with ``u = value`` on each node set of ``fixed``.

    Parameters
    ----------
    X, T : nodes (mm) and tetrahedra
    fixed : dict
        ``{value: node ids}`` (or a list of ``(node ids, values)`` pairs): the Dirichlet data.
    rhs : callable, optional
        ``f(x, y, z)`` of the right-hand side (arrays in, array out), assembled with scikit-fem's
        quadrature; default 0.
    K : sparse matrix, optional
        The stiffness matrix, when several problems share the mesh.

    Returns
    -------
    (n,) float ndarray
    """
    import scipy.sparse.linalg as spla
    from skfem import LinearForm

    X = np.asarray(X, float)
    n = X.shape[0]
    K = stiffness(X, T) if K is None else K
    u = np.zeros(n)
    is_fixed = np.zeros(n, bool)
    pairs = [(nodes, value) for value, nodes in fixed.items()] if isinstance(fixed, dict) else fixed
    for nodes, values in pairs:
        nodes = np.asarray(nodes, np.int64)
        if nodes.size == 0:
            raise ValueError("solve_laplace: an empty set of Dirichlet nodes")
        if nodes.min() < 0 or nodes.max() >= n:
            raise ValueError(f"solve_laplace: Dirichlet node ids must be in 0..{n - 1}, found "
                             f"{int(nodes.min())}..{int(nodes.max())}")
        u[nodes] = values
        is_fixed[nodes] = True
    b = np.zeros(n)
    if rhs is not None:
        @LinearForm
        def load(v, w):
            return rhs(*w.x) * v

        b = load.assemble(_basis(X, T))
    free = ~is_fixed
    if not free.any():
        return u
    A = K[free][:, free]
    r = b[free] - K[free][:, is_fixed] @ u[is_fixed]
    d = A.diagonal()
    M = spla.LinearOperator(A.shape, matvec=lambda x: x / d)
    sol, info = spla.cg(A, r, rtol=rtol, atol=0.0, maxiter=20 * n, M=M, x0=np.full(r.size, u[is_fixed].mean()))
    if info != 0:
        raise RuntimeError(f"solve_laplace: conjugate gradients did not converge (info {info})")
    u[free] = sol
    return u


def element_gradients(X, T, u) -> np.ndarray:
    """The (constant) gradient of the P1 field ``u`` in every tetrahedron, ``(m, 3)``."""
    X, T, u = np.asarray(X, float), np.asarray(T), np.asarray(u, float)
    P = X[T]
    J = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 0], P[:, 3] - P[:, 0]], axis=1)  # rows: edge vectors
    du = u[T[:, 1:]] - u[T[:, :1]]  # (m, 3)
    return np.linalg.solve(J, du[..., None])[..., 0]
