"""Combinatorial checks of triangle meshes: closed, manifold, oriented, genus.

These run in NumPy before any libigl call, so a broken mesh is reported by name instead
of crashing the interpreter.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._validate import as_mesh

__all__ = ["MeshReport", "mesh_report", "oriented_closed_mesh"]


@dataclass(frozen=True)
class MeshReport:
    """Topological facts about a triangle mesh."""

    n_vertices: int
    n_faces: int
    n_edges: int
    n_boundary_edges: int
    n_nonmanifold_edges: int
    n_nonmanifold_vertices: int
    n_unreferenced_vertices: int
    n_degenerate_faces: int
    n_duplicate_faces: int
    n_misoriented_edges: int
    n_components: int
    euler_characteristic: int
    signed_volume: float

    @property
    def closed(self) -> bool:
        return self.n_boundary_edges == 0

    @property
    def manifold(self) -> bool:
        return self.n_nonmanifold_edges == 0 and self.n_nonmanifold_vertices == 0

    @property
    def consistently_oriented(self) -> bool:
        return self.n_misoriented_edges == 0

    @property
    def watertight(self) -> bool:
        return self.closed and self.manifold and self.consistently_oriented

    @property
    def genus(self) -> int | None:
        """Total genus of a closed manifold mesh (``sum_c (2 - chi_c) / 2``); else None."""
        if not (self.closed and self.manifold):
            return None
        return (2 * self.n_components - self.euler_characteristic) // 2

    def as_dict(self) -> dict:
        d = asdict(self)
        d.update(closed=self.closed, manifold=self.manifold, watertight=self.watertight,
                 consistently_oriented=self.consistently_oriented, genus=self.genus)
        return d


def _nonmanifold_vertices(F: np.ndarray, n: int) -> int:
    """Vertices whose incident faces do not form a single edge-connected fan."""
    m = F.shape[0]
    # corner (f, c) at vertex F[f, c]; two corners at the same vertex are fan-adjacent
    # when their faces share an edge through that vertex.
    corner_v = F.ravel()
    corner_id = np.arange(3 * m)
    # half-edges (v -> w) with the corner at v; the corner at v of the face across edge
    # {v, w} is found by matching the unordered edge and the vertex.
    pairs = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        for cv, other in ((a, b), (b, a)):
            pairs.append(np.stack([F[:, cv], F[:, other], 3 * np.arange(m) + cv], axis=1))
    P = np.concatenate(pairs)  # rows: vertex, neighbour, corner
    order = np.lexsort((P[:, 1], P[:, 0]))
    P = P[order]
    same = np.all(P[1:, :2] == P[:-1, :2], axis=1)
    i = P[:-1][same, 2]
    j = P[1:][same, 2]
    A = sp.coo_matrix((np.ones(i.size), (i, j)), shape=(3 * m, 3 * m))
    _, lab = connected_components(A, directed=False)
    # distinct fan labels per vertex
    uniq = np.unique(np.stack([corner_v, lab[corner_id]], axis=1), axis=0)
    fans_per_vertex = np.bincount(uniq[:, 0], minlength=n)
    return int(np.sum(fans_per_vertex > 1))


def mesh_report(V, F) -> MeshReport:
    """Count boundary, non-manifold, mis-oriented and degenerate elements of a mesh.

    Parameters
    ----------
    V : (n, 3) float ndarray
    F : (m, 3) int ndarray

    Returns
    -------
    MeshReport
    """
    V, F = as_mesh(V, F)
    n, m = V.shape[0], F.shape[0]
    H = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])  # directed half-edges
    U = np.sort(H, axis=1)
    E, inv, counts = np.unique(U, axis=0, return_inverse=True, return_counts=True)
    inv = inv.ravel()
    n_boundary = int(np.sum(counts == 1))
    n_nonmanifold_e = int(np.sum(counts > 2))
    _, dcounts = np.unique(H, axis=0, return_counts=True)
    n_misoriented = int(np.sum(dcounts > 1))
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    X = V[F]
    area2 = np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    scale = max(float(np.ptp(V, axis=0).max()), np.finfo(float).tiny)
    degenerate |= area2 <= 1e-12 * scale * scale
    n_dup = m - np.unique(np.sort(F, axis=1), axis=0).shape[0]
    referenced = np.zeros(n, bool)
    referenced[F.ravel()] = True
    A = sp.coo_matrix((np.ones(E.shape[0]), (E[:, 0], E[:, 1])), shape=(n, n))
    n_comp, labels = connected_components(A, directed=False)
    n_comp -= int(np.sum(~referenced))  # isolated vertices are not components of the surface
    nm_vertices = _nonmanifold_vertices(F, n) if n_nonmanifold_e == 0 else 0
    x0, x1, x2 = X[:, 0], X[:, 1], X[:, 2]
    vol = float(np.sum(x0 * np.cross(x1, x2)) / 6.0)
    chi = int(np.sum(referenced)) - E.shape[0] + m
    return MeshReport(
        n_vertices=n,
        n_faces=m,
        n_edges=int(E.shape[0]),
        n_boundary_edges=n_boundary,
        n_nonmanifold_edges=n_nonmanifold_e,
        n_nonmanifold_vertices=nm_vertices,
        n_unreferenced_vertices=int(np.sum(~referenced)),
        n_degenerate_faces=int(np.sum(degenerate)),
        n_duplicate_faces=int(n_dup),
        n_misoriented_edges=n_misoriented,
        n_components=int(n_comp),
        euler_characteristic=chi,
        signed_volume=vol,
    )


def oriented_closed_mesh(V, F, name: str = "mesh") -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Validate a closed manifold mesh and orient it outward.

    Refuses (``ValueError`` naming the problem) a mesh that has unreferenced vertices,
    degenerate or duplicate faces, boundary or non-manifold edges, non-manifold vertices,
    or inconsistently oriented faces. A consistently but inward-oriented mesh (negative
    enclosed volume) is flipped, and a note says so.

    Returns
    -------
    V : (n, 3) ndarray
    F : (m, 3) ndarray
        Outward-oriented faces.
    notes : list of str
        What was changed (empty when nothing was).
    """
    V, F = as_mesh(V, F, f"{name}: vertices", f"{name}: faces")
    r = mesh_report(V, F)
    problems = []
    if r.n_unreferenced_vertices:
        problems.append(f"{r.n_unreferenced_vertices} unreferenced vertices")
    if r.n_degenerate_faces:
        problems.append(f"{r.n_degenerate_faces} degenerate (zero-area or repeated-index) faces")
    if r.n_duplicate_faces:
        problems.append(f"{r.n_duplicate_faces} duplicate faces")
    if r.n_boundary_edges:
        problems.append(f"not closed: {r.n_boundary_edges} boundary edges (holes)")
    if r.n_nonmanifold_edges:
        problems.append(f"not manifold: {r.n_nonmanifold_edges} edges shared by more than two faces")
    if r.n_nonmanifold_vertices:
        problems.append(f"not manifold: {r.n_nonmanifold_vertices} vertices where separate fans touch")
    if r.n_misoriented_edges:
        problems.append(
            f"inconsistently oriented: {r.n_misoriented_edges} edges are traversed in the same "
            "direction by both faces"
        )
    if problems:
        raise ValueError(f"{name}: not a valid closed surface: " + "; ".join(problems))
    notes = []
    if r.signed_volume < 0:
        F = F[:, [0, 2, 1]].copy()
        notes.append(f"{name}: faces were oriented inward (volume {r.signed_volume:.6g}); flipped to outward")
    return V, F, notes
