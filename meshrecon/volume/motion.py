"""A tetrahedral myocardium through the cardiac cycle: one connectivity, nodes moved frame by frame.

Every frame of a ``meshrecon cycle`` fit is the same template in a new position, so the same
midpoint subdivision (:func:`meshrecon.volume.tetmesh.subdivide`) gives every frame's surface
nodes in the order of the reference frame's tetrahedral mesh. The interior nodes follow by a
harmonic extension of the surface displacement ``d``: ``-div(k grad d) = 0`` on the reference
tetrahedra (P1), ``d`` given on every boundary node, with each element's coefficient
``k_e = mean(vol) / vol_e`` (:func:`stiffened_laplacian`): the "Jacobian-based stiffening" of
ALE mesh motion (Tezduyar et al.), so that the small tetrahedra where the wall is thin move
nearly rigidly and the large ones absorb the deformation. On the real patient's 25-frame cine
the plain extension (``k = 1``) turned a tetrahedron inside out in 9 frames, the stiffened one in
1. The interior block of the matrix is factorised once (SuperLU) and reused for the three
components of every frame.

A harmonic map of a convex-ish wall is usually one-to-one, but nothing guarantees it; every
tetrahedron of every frame is therefore checked, and a frame where one would turn inside out is
moved instead in steps from its neighbour towards the reference frame (the displacement
extended on the previous step's tetrahedra), which follows large motions that a single
extension cannot. A frame that still inverts a tetrahedron is an error that names it.

The reference frame's fibres are pushed forward to each frame by the element's deformation
gradient ``F_e = D_k D_0^-1`` (edge matrices), ``f_k = F_e f / |F_e f|``: the fibre direction
in the deformed wall, for post-processing; mechanics solvers use the reference ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .tetmesh import TetMesh, dihedral_angles, subdivide, tet_volumes

__all__ = ["MovingTetMesh", "move_with_surface", "stiffened_laplacian", "deformation_gradients", "push_forward"]

#: Sub-steps tried, at most, for a frame whose single harmonic extension inverts a tetrahedron.
MAX_SUBSTEPS = 8


@dataclass
class MovingTetMesh:
    """The reference :class:`~meshrecon.volume.tetmesh.TetMesh` and its node positions in every frame.

    Attributes
    ----------
    reference : TetMesh
    frames : (k,) int ndarray
        Frame numbers.
    X : (k, n, 3) float ndarray
        Node positions (world mm) of each frame; ``X[reference_index]`` is ``reference.X``.
    reference_index : int
    per_frame : list of dict
        Per frame: ``frame``, ``volume_ml``, ``min_tet_volume_mm3``, ``inverted``,
        ``min_dihedral_deg``, ``substeps``.
    """

    reference: TetMesh
    frames: np.ndarray
    X: np.ndarray
    reference_index: int
    per_frame: list = field(default_factory=list)

    @property
    def smallest_tet_volume_mm3(self) -> float:
        return float(min(r["min_tet_volume_mm3"] for r in self.per_frame))


def _edge_matrices(X, T) -> np.ndarray:
    """``(m, 3, 3)``: each tetrahedron's edges from its node 0, as columns."""
    P = np.asarray(X, float)[np.asarray(T)]
    return np.transpose(P[:, 1:] - P[:, :1], (0, 2, 1))


def stiffened_laplacian(X, T, exponent: float = 1.0):
    """The P1 matrix ``K_ij = sum_e k_e int_e grad phi_i . grad phi_j``, ``k_e = (mean(vol) / vol_e)^exponent``
    (scipy CSR, ``(n, n)``; ``exponent`` 0 is the plain stiffness of
    :func:`meshrecon.volume.laplace.stiffness`).

    Notes
    -----
    On a tetrahedron with edge matrix ``D = [x1 - x0, x2 - x0, x3 - x0]`` the barycentric gradients
    are the columns of ``D^-1`` (for ``lambda_1..3``) and minus their sum (``lambda_0``); the element
    matrix is ``k_e vol_e G^T G``.
    """
    import scipy.sparse as sp

    X, T = np.asarray(X, float), np.asarray(T, np.int64)
    D = _edge_matrices(X, T)
    vol = np.abs(np.linalg.det(D)) / 6.0
    Dinv = np.linalg.inv(D)  # row i: the gradient of lambda_{i+1}
    G = np.concatenate([-Dinv.sum(axis=1, keepdims=True), Dinv], axis=1)  # (m, 4, 3)
    k = (vol.mean() / vol) ** float(exponent)
    Ke = (k * vol)[:, None, None] * np.einsum("mik,mjk->mij", G, G)
    rows = np.repeat(T, 4, axis=1).ravel()
    cols = np.tile(T, (1, 4)).ravel()
    return sp.csr_matrix((Ke.ravel(), (rows, cols)), shape=(X.shape[0], X.shape[0]))


def _interior_solver(X, T, boundary):
    import scipy.sparse.linalg as spla

    K = stiffened_laplacian(X, T)
    free = np.setdiff1d(np.arange(X.shape[0]), boundary)
    lu = spla.splu(K[free][:, free].tocsc())
    coupling = K[free][:, boundary]

    def extend(d_boundary):
        """Nodal displacement ``(n, 3)`` harmonic inside, ``d_boundary`` on the boundary nodes."""
        d = np.zeros((X.shape[0], 3))
        d[boundary] = d_boundary
        d[free] = lu.solve(-np.asarray(coupling @ d_boundary))
        return d

    return extend


def _frame_quality(X, T) -> dict:
    vol = tet_volumes(X, T)
    return {"volume_ml": float(vol.sum() / 1000.0), "min_tet_volume_mm3": float(vol.min()),
            "inverted": int(np.count_nonzero(vol <= 0)), "min_dihedral_deg": float(dihedral_angles(X, T).min())}


def move_with_surface(reference: TetMesh, surfaces, F, frames, reference_index: int) -> MovingTetMesh:
    """Node positions of ``reference`` in every frame, from each frame's surface.

    Parameters
    ----------
    reference : TetMesh
        Tetrahedra of ``surfaces[reference_index]`` (:func:`~meshrecon.volume.tetmesh.tetrahedralize`
        of it, so its ``levels`` and ``surface_nodes`` apply to every frame).
    surfaces : (k, nv, 3) float
        The fitted surface's vertices in each frame (one template: the faces ``F`` of all).
    F : (nf, 3) int
    frames : (k,) int
    reference_index : int

    Raises
    ------
    RuntimeError
        A frame inverts a tetrahedron even when moved in :data:`MAX_SUBSTEPS` steps.
    """
    surfaces = np.asarray(surfaces, float)
    T = reference.T
    boundary = reference.surface_nodes
    if np.unique(reference.facets).size != boundary.size:
        raise RuntimeError("the reference mesh has boundary nodes that are not surface vertices")
    ref_surface = subdivide(surfaces[reference_index], F, reference.levels)[0]
    if not np.allclose(ref_surface, reference.X[boundary], atol=1e-9):
        raise ValueError("the reference frame's surface is not the one the tetrahedra were built from")
    extend = _interior_solver(reference.X, T, boundary)
    X = np.empty((surfaces.shape[0], reference.n_nodes, 3))
    per_frame = []
    for k in range(surfaces.shape[0]):
        target = subdivide(surfaces[k], F, reference.levels)[0]
        Xk = reference.X + extend(target - ref_surface)
        q = _frame_quality(Xk, T)
        steps = 1
        while q["inverted"] and steps < MAX_SUBSTEPS:
            steps *= 2
            Xk = reference.X.copy()
            for j in range(1, steps + 1):  # re-extend from the moved mesh, in equal steps of the surface
                step_extend = _interior_solver(Xk, T, boundary)
                goal = ref_surface + (target - ref_surface) * (j / steps)
                Xk = Xk + step_extend(goal - Xk[boundary])
            q = _frame_quality(Xk, T)
        q.update(frame=int(frames[k]), substeps=steps)
        per_frame.append(q)
        X[k] = Xk
    bad = [q for q in per_frame if q["inverted"]]
    if bad:
        raise RuntimeError("tetrahedra turn inside out when the mesh follows the surface (even in "
                           f"{MAX_SUBSTEPS} steps) in frame(s) " + ", ".join(f"{q['frame']} ({q['inverted']})" for q in bad)
                           + ": the wall is folded or nearly touches itself there; leave them out (--exclude-frames "
                           + " ".join(str(q["frame"]) for q in bad) + ") or try a coarser --edge")
    return MovingTetMesh(reference=reference, frames=np.asarray(frames, np.int64), X=X,
                         reference_index=int(reference_index), per_frame=per_frame)


def deformation_gradients(X0, X1, T) -> np.ndarray:
    """The constant deformation gradient ``F_e`` of each tetrahedron from ``X0`` to ``X1``, ``(m, 3, 3)``."""
    return _edge_matrices(X1, T) @ np.linalg.inv(_edge_matrices(X0, T))


def push_forward(Fe, f) -> np.ndarray:
    """Unit directions ``F_e f / |F_e f|`` of reference directions ``f`` (m, 3)."""
    g = np.einsum("mij,mj->mi", Fe, f)
    return g / np.linalg.norm(g, axis=1, keepdims=True)
