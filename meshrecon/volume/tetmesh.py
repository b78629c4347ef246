"""Tetrahedra of a closed surface: gmsh's HXT mesher, the surface kept exactly, quality measured.

The fitted surface (2 000 faces, edges of about 6 mm) is first refined by midpoint subdivision
(:func:`igl.upsample`: every triangle into four in its own plane, so the surface and its enclosed
volume do not change) until its edges are near the target length; gmsh then fills it with
tetrahedra (``Mesh.Algorithm3D = 10``, HXT: parallel Delaunay refinement and optimisation)
without touching the boundary triangulation: every surface vertex is a node, every surface
triangle a tetrahedron's face, and the tetrahedra's volume equals the surface's to rounding.

Why gmsh: among the pip-installable meshers, it is the one that keeps a given triangulation
(fTetWild, through ``pytetwild``, re-meshes the surface within a tolerance; TetGen's wrappers are
AGPL), meshes 140 000 tetrahedra in under 2 s on two cores, and is maintained. Its licence is
the GPL (v2 or later), which is why it is an optional dependency of this MIT package
(``pip install meshrecon[volume]``), imported only here.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

__all__ = ["TetMesh", "tetrahedralize", "refine_surface", "refinement_levels", "subdivide", "tet_quality",
           "dihedral_angles", "tet_volumes", "gmsh_tag_index", "FACET_TAGS"]

#: Boundary facet ids of an LV myocardium (the template's regions plus one).
FACET_TAGS = {"endocardium": 1, "epicardium": 2, "base": 3}


@dataclass
class TetMesh:
    """Nodes (world mm), positively oriented tetrahedra and the tagged boundary facets.

    Attributes
    ----------
    X : (n, 3) float ndarray
    T : (m, 4) int ndarray
        Every tetrahedron with positive volume (``det[x1-x0, x2-x0, x3-x0] > 0``).
    facets : (k, 3) int ndarray
        The boundary triangles (node ids), outward.
    facet_tags : (k,) int ndarray
        :data:`FACET_TAGS` of each boundary triangle.
    surface_nodes : (s,) int ndarray
        Node ids of the (refined) input surface's vertices, in its order.
    levels : int
        How many times the input surface was midpoint-subdivided (:func:`refine_surface`):
        the same subdivision of another frame of the same template gives its surface nodes.
    notes : list of str
    """

    X: np.ndarray
    T: np.ndarray
    facets: np.ndarray
    facet_tags: np.ndarray
    surface_nodes: np.ndarray
    levels: int = 0
    notes: list = field(default_factory=list)

    @property
    def n_nodes(self) -> int:
        return int(self.X.shape[0])

    @property
    def n_tets(self) -> int:
        return int(self.T.shape[0])

    def facet_nodes(self, tag: int) -> np.ndarray:
        """Sorted unique node ids of the boundary facets with ``tag``."""
        return np.unique(self.facets[self.facet_tags == tag])


def refinement_levels(V, F, edge_mm: float, most: int = 6) -> int:
    """How many midpoint subdivisions bring the mean edge of ``(V, F)`` to at most ``1.25 * edge_mm``."""
    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    e = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    return int(min(most, max(0, np.ceil(np.log2(e / (1.25 * edge_mm))))))


def subdivide(V, F, levels: int):
    """``(V, F)`` midpoint-subdivided ``levels`` times (:func:`igl.upsample`: each triangle into four in
    its own plane, so the shape does not change). Every frame of one template gets the same faces."""
    import igl

    V, F = np.asarray(V, float), np.asarray(F, np.int64)
    if levels:
        V, F = igl.upsample(V, F, int(levels))
    return np.asarray(V, float), np.asarray(F, np.int64)


def refine_surface(V, F, face_tags, edge_mm: float):
    """Midpoint-subdivide ``(V, F)`` until its mean edge is at most ``1.25 * edge_mm``.

    Returns ``(V, F, face_tags, levels)``; each new triangle keeps its parent's tag (libigl's
    ``upsample`` writes a face's four children in consecutive rows, level after level).
    """
    levels = refinement_levels(V, F, edge_mm)
    Vr, Fr = subdivide(V, F, levels)
    return Vr, Fr, np.repeat(np.asarray(face_tags, np.int64), 4**levels), levels


def tet_volumes(X, T) -> np.ndarray:
    """Signed volumes (mm^3) of the tetrahedra."""
    P = np.asarray(X, float)[np.asarray(T)]
    return np.einsum("ij,ij->i", np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), P[:, 3] - P[:, 0]) / 6.0


_EDGES_OF_FACE = ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))
_DIHEDRAL_PAIRS = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))  # the faces meeting at each edge


def dihedral_angles(X, T) -> np.ndarray:
    """The six dihedral angles (degrees) of every tetrahedron, ``(m, 6)``."""
    P = np.asarray(X, float)[np.asarray(T)]
    normals = []
    for a, b, c in _EDGES_OF_FACE:
        n = np.cross(P[:, b] - P[:, a], P[:, c] - P[:, a])
        opposite = ({0, 1, 2, 3} - {a, b, c}).pop()
        # orient every face normal outwards (away from the opposite vertex)
        s = np.sign(np.einsum("ij,ij->i", n, P[:, opposite] - P[:, a]))
        normals.append(-n * s[:, None] / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300))
    out = np.empty((P.shape[0], 6))
    for k, (i, j) in enumerate(_DIHEDRAL_PAIRS):
        out[:, k] = 180.0 - np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", normals[i], normals[j]), -1, 1)))
    return out


def tet_quality(X, T) -> dict:
    """Element quality: volumes, dihedral angles and the radius ratio ``3 r_in / R_circ`` (1: regular)."""
    X, T = np.asarray(X, float), np.asarray(T)
    vol = tet_volumes(X, T)
    P = X[T]
    areas = sum(0.5 * np.linalg.norm(np.cross(P[:, b] - P[:, a], P[:, c] - P[:, a]), axis=1)
                for a, b, c in _EDGES_OF_FACE)
    r_in = 3.0 * np.abs(vol) / areas
    # circumradius: |a^2 (b x c) + b^2 (c x a) + c^2 (a x b)| / (12 V) with a, b, c from vertex 0
    a, b, c = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0], P[:, 3] - P[:, 0]
    num = (np.sum(a * a, 1)[:, None] * np.cross(b, c) + np.sum(b * b, 1)[:, None] * np.cross(c, a)
           + np.sum(c * c, 1)[:, None] * np.cross(a, b))
    R = np.linalg.norm(num, axis=1) / (12.0 * np.maximum(np.abs(vol), 1e-300))
    ratio = 3.0 * r_in / R
    dih = dihedral_angles(X, T)
    edges = np.concatenate([np.linalg.norm(P[:, i] - P[:, j], axis=1) for i, j in _DIHEDRAL_PAIRS])
    q = lambda x, p: float(np.percentile(x, p))  # noqa: E731
    return {
        "tets": int(T.shape[0]), "nodes": int(X.shape[0]),
        "volume_ml": float(vol.sum() / 1000.0), "min_tet_volume_mm3": float(vol.min()),
        "inverted": int(np.count_nonzero(vol <= 0)),
        "min_dihedral_deg": float(dih.min()), "dihedral_deg_p1": q(dih.min(1), 1), "dihedral_deg_p50": q(dih.min(1), 50),
        "max_dihedral_deg": float(dih.max()),
        "radius_ratio_min": float(ratio.min()), "radius_ratio_p1": q(ratio, 1), "radius_ratio_mean": float(ratio.mean()),
        "edge_mm_mean": float(edges.mean()), "edge_mm_p5": q(edges, 5), "edge_mm_p95": q(edges, 95),
    }


#: Smallest dihedral angle (degrees) accepted without a further optimisation pass.
MIN_DIHEDRAL_DEG = 10.0
#: gmsh's optimisers tried in turn while a tetrahedron is flatter than :data:`MIN_DIHEDRAL_DEG`
#: (HXT is multithreaded and not deterministic: about one run in five leaves a sliver whose four
#: nodes lie on the kept surface; relocating its neighbours removes it, Netgen's pass is slower).
POLISH = ("Relocate3D", "Netgen")


def gmsh_tag_index(tags) -> np.ndarray:
    """Row of each gmsh node tag (``index[tag]``; -1 where no node has that tag)."""
    tags = np.asarray(tags, np.int64)
    index = np.full(int(tags.max()) + 1, -1, np.int64)
    index[tags] = np.arange(tags.size)
    return index


def _gmsh_tetrahedra(gmsh):
    """The current model's nodes ``X``, linear tetrahedra ``T`` (rows of ``X``) and tag -> row ``index``."""
    etypes, _, conn = gmsh.model.mesh.getElements(3)
    if 4 not in list(etypes):
        raise RuntimeError("gmsh produced no tetrahedra; is the surface closed?")
    tags_n, coords, _ = gmsh.model.mesh.getNodes()
    index = gmsh_tag_index(tags_n)
    T = index[np.asarray(conn[list(etypes).index(4)], np.int64).reshape(-1, 4)]
    return np.asarray(coords, float).reshape(-1, 3), T, index


def tetrahedralize(V, F, face_tags, edge_mm: float = 1.5, threads: int | None = None) -> TetMesh:
    """Tetrahedra of the closed surface ``(V, F)`` with edges of about ``edge_mm`` (mm).

    Parameters
    ----------
    V, F : the closed, outward-oriented, self-intersection-free surface (world mm)
    face_tags : (m,) int
        A boundary id per face (kept on the refined facets).
    edge_mm : float
        Target edge length inside and, after refinement, on the surface.
    threads : int, optional
        gmsh's threads (default: ``$MESHRECON_THREADS`` or the usable cores).

    Raises
    ------
    ImportError
        gmsh is not installed (``pip install meshrecon[volume]``).
    RuntimeError
        gmsh failed, or produced tetrahedra that do not fill the surface.
    """
    from .._validate import as_positive_float

    edge_mm = as_positive_float(edge_mm, "--edge")
    if not 0.2 <= edge_mm <= 20.0:
        raise ValueError(f"--edge: expected a target edge length of 0.2-20 mm, got {edge_mm:g}")
    try:
        import gmsh
    except (ImportError, OSError) as exc:
        raise ImportError(f"tetrahedral meshes need gmsh (GPL, an optional dependency): pip install "
                          f"'meshrecon[volume]'; on Linux its wheel needs the X/OpenGL client libraries (Debian: "
                          f"libglu1-mesa libxcursor1 libxft2 libxinerama1, which ./setup.sh installs) "
                          f"({type(exc).__name__}: {exc})") from None
    Vr, Fr, tags, levels = refine_surface(V, F, face_tags, edge_mm)
    if threads is None:
        threads = int(os.environ.get("MESHRECON_THREADS") or len(os.sched_getaffinity(0)))
    gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", max(1, threads))
        gmsh.model.add("myocardium")
        surf = gmsh.model.addDiscreteEntity(2)
        gmsh.model.mesh.addNodes(2, surf, np.arange(1, Vr.shape[0] + 1), Vr.ravel())
        gmsh.model.mesh.addElementsByType(surf, 2, [], (Fr + 1).ravel())
        loop = gmsh.model.geo.addSurfaceLoop([surf])
        gmsh.model.geo.addVolume([loop])
        gmsh.model.geo.synchronize()
        gmsh.option.setNumber("Mesh.MeshSizeMax", edge_mm)
        gmsh.option.setNumber("Mesh.MeshSizeMin", 0.25 * edge_mm)
        gmsh.option.setNumber("Mesh.Algorithm3D", 10)
        gmsh.option.setNumber("Mesh.Optimize", 1)
        try:
            gmsh.model.mesh.generate(3)
        except Exception as exc:  # gmsh raises a bare Exception with its log line
            raise RuntimeError(f"gmsh could not fill the surface with tetrahedra ({exc}); is it closed and free "
                               "of self-intersections?") from None
        X, T, index = _gmsh_tetrahedra(gmsh)
        polished = []
        for method in POLISH:  # slivers gmsh's own pass left (four surface nodes: only relocation helps)
            if dihedral_angles(X, T).min() >= MIN_DIHEDRAL_DEG:
                break
            gmsh.model.mesh.optimize(method)
            polished.append(method)
            X, T, index = _gmsh_tetrahedra(gmsh)
    finally:
        gmsh.finalize()
    used = np.unique(T)
    if used.size < X.shape[0]:  # drop nodes no tetrahedron uses (gmsh keeps none, but be sure)
        remap = np.full(X.shape[0], -1, np.int64)
        remap[used] = np.arange(used.size)
        X, T = X[used], remap[T]
        index = np.where(index >= 0, remap[np.maximum(index, 0)], -1)
    surface_nodes = index[np.arange(1, Vr.shape[0] + 1)]
    if np.any(surface_nodes < 0) or not np.allclose(X[surface_nodes], Vr, atol=1e-9):
        raise RuntimeError("gmsh moved or dropped surface vertices; the boundary was not kept")
    vol = tet_volumes(X, T)
    flip = vol < 0
    T[flip] = T[flip][:, [0, 2, 1, 3]]
    if np.any(tet_volumes(X, T) <= 0):
        raise RuntimeError(f"{int(np.count_nonzero(tet_volumes(X, T) <= 0))} degenerate tetrahedra")
    facets = surface_nodes[Fr]
    return TetMesh(X=X, T=T, facets=facets, facet_tags=tags, surface_nodes=surface_nodes, levels=levels,
                   notes=[f"surface refined to {Fr.shape[0]} triangles (midpoint subdivision, shape unchanged); "
                          f"gmsh {gmsh.__version__} HXT, {threads} thread(s)"
                          + (f", then gmsh's {' and '.join(polished)} optimisation (a tetrahedron had a dihedral "
                             f"angle below {MIN_DIHEDRAL_DEG:g} degrees)" if polished else "")])
