"""Small meshes built in code for the tests."""

from __future__ import annotations

import igl
import numpy as np


def tetrahedron():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    F = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return V, F


def icosphere(level: int = 2, radius: float = 1.0):
    V, F = igl.icosahedron()
    if level:
        V, F = igl.upsample(V, F, level)
    V = radius * V / np.linalg.norm(V, axis=1)[:, None]
    return np.ascontiguousarray(V, dtype=float), np.ascontiguousarray(F, dtype=np.int64)


def bumpy_sphere(level: int = 2, seed: int = 11, amplitude: float = 0.08):
    """An icosphere with smooth random radial bumps (no symmetric coincidences)."""
    V, F = icosphere(level)
    rng = np.random.default_rng(seed)
    r = 1 + amplitude * rng.standard_normal(V.shape[0])
    return V * r[:, None], F


def squashed_icosahedron():
    """Icosahedron flattened along z: has obtuse triangles (max angle ~118 degrees)."""
    V, F = igl.icosahedron()
    return np.asarray(V, float) * [1.0, 1.0, 0.3], np.asarray(F, np.int64)


def unit_cube():
    V = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
    F = np.array(
        [[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
         [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]
    )
    return V, F


def torus(n_major: int = 24, n_minor: int = 12, R: float = 3.0, r: float = 1.0):
    u = 2 * np.pi * np.arange(n_major) / n_major
    v = 2 * np.pi * np.arange(n_minor) / n_minor
    U, W = np.meshgrid(u, v, indexing="ij")
    V = np.stack([(R + r * np.cos(W)) * np.cos(U), (R + r * np.cos(W)) * np.sin(U), r * np.sin(W)], -1).reshape(-1, 3)
    idx = lambda i, j: (i % n_major) * n_minor + (j % n_minor)  # noqa: E731
    F = []
    for i in range(n_major):
        for j in range(n_minor):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            F += [[a, b, c], [a, c, d]]
    return V, np.array(F)


def deformed_template(template, seed: int = 5, amplitude: float = 3.0, n_modes: int = 16):
    """The template pushed along random low graph-harmonic modes (a smooth random shape)."""
    from meshrecon.ghd import GHDParams, ghd_vertices
    from meshrecon.ghd.harmonics import harmonic_basis

    basis = harmonic_basis(template.V, template.F, n_modes=n_modes)
    p = GHDParams.identity(n_modes)
    rng = np.random.default_rng(seed)
    p.phi[1:] = amplitude * np.sqrt(template.n_vertices) * rng.standard_normal((n_modes - 1, 3)) / n_modes
    return ghd_vertices(basis, p), template.F


def band_points(V, F, n: int, width: float, seed: int = 0, margin: float = 5.0):
    """Random points within ``width`` mm of the surface (away from the wall's medial surface)."""
    rng = np.random.default_rng(seed)
    P = rng.uniform(V.min(0) - margin, V.max(0) + margin, (20 * n, 3))
    d = np.sqrt(igl.point_mesh_squared_distance(P, V, F)[0])
    P = P[(d < width) & (d > 1e-3)]
    return P[:n]


def dipole_layer(template, n_points: int, seed: int = 8):
    """The template's vertex dipoles (area-weighted normals) and points filling its box."""
    from meshrecon import geometry as G

    V, F = template.V, template.F
    M = G.vertex_normals(V, F) * G.mixed_voronoi_areas(V, F)[:, None]
    Q = np.random.default_rng(seed).uniform(V.min(0) - 10, V.max(0) + 10, (n_points, 3))
    return V, M, Q
