"""Tetrahedral meshes: element volumes, dihedral angles and quality on known tetrahedra, the surface's
refinement and its tags, gmsh's tetrahedra that keep the surface, and what is refused."""

import numpy as np
import pytest

import _meshes
from meshrecon.volume.tetmesh import (dihedral_angles, refine_surface, refinement_levels, subdivide, tet_quality,
                                      tet_volumes, tetrahedralize)

#: A regular tetrahedron of edge sqrt(8) (positively oriented) and a right-angled corner of the unit cube.
REGULAR = np.array([[1.0, 1, 1], [-1, 1, -1], [1, -1, -1], [-1, -1, 1]])
CORNER = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])


def test_volumes_angles_and_quality_of_known_tetrahedra():
    T = np.array([[0, 1, 2, 3]])
    assert tet_volumes(REGULAR, T)[0] == pytest.approx(8.0 / 3.0)  # edge a: a^3 / (6 sqrt 2)
    assert tet_volumes(REGULAR, T[:, [0, 2, 1, 3]])[0] == pytest.approx(-8.0 / 3.0)  # swapped: negative
    np.testing.assert_allclose(dihedral_angles(REGULAR, T), np.degrees(np.arccos(1.0 / 3.0)))  # 70.53 degrees
    np.testing.assert_allclose(np.sort(dihedral_angles(CORNER, T)[0]), [54.7356103, 54.7356103, 54.7356103, 90, 90, 90])
    assert tet_volumes(CORNER, T)[0] == pytest.approx(1.0 / 6.0)
    q = tet_quality(REGULAR, T)
    assert q["inverted"] == 0 and q["min_dihedral_deg"] == pytest.approx(70.528779, abs=1e-5)
    assert q["volume_ml"] == pytest.approx(8.0 / 3.0 / 1000.0)
    flat = REGULAR.copy()
    flat[3] = flat[:3].mean(axis=0)  # a sliver: all four in one plane
    assert tet_quality(flat, T)["min_dihedral_deg"] < 1e-6


def test_refinement_keeps_the_shape_and_every_face_its_tag():
    V, F = _meshes.icosphere(1, radius=10.0)
    tags = np.arange(F.shape[0]) % 3
    levels = refinement_levels(V, F, 1.0)
    e = np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean()
    assert e / 2**levels <= 1.25 and e / 2 ** (levels - 1) > 1.25  # the fewest subdivisions that reach the target
    Vr, Fr, tr, lv = refine_surface(V, F, tags, 1.0)
    assert lv == levels and Fr.shape[0] == F.shape[0] * 4**levels
    np.testing.assert_array_equal(tr, np.repeat(tags, 4**levels))
    np.testing.assert_allclose(Vr[: V.shape[0]], V)  # the original vertices come first, unmoved
    # every child lies in its parent's plane: the midpoint subdivision does not change the shape
    parent = np.repeat(np.arange(F.shape[0]), 4**levels)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    off = np.einsum("ij,ij->i", Vr[Fr].mean(axis=1) - V[F[parent, 0]], n[parent])
    assert np.abs(off).max() < 1e-9
    assert subdivide(V, F, 0)[1].shape == F.shape


def test_gmsh_fills_a_sphere_and_keeps_its_surface():
    pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")
    from meshrecon.geometry import enclosed_volume

    V, F = _meshes.icosphere(2, radius=10.0)
    mesh = tetrahedralize(V, F, np.zeros(F.shape[0], np.int64), 3.0, threads=1)
    np.testing.assert_array_equal(mesh.X[mesh.surface_nodes[: V.shape[0]]], V)
    assert np.all(tet_volumes(mesh.X, mesh.T) > 0)
    assert tet_volumes(mesh.X, mesh.T).sum() == pytest.approx(enclosed_volume(*subdivide(V, F, mesh.levels)), rel=1e-9)
    assert mesh.n_tets > 100 and set(np.unique(mesh.facet_tags)) == {0}


def test_bad_edges_are_refused_before_gmsh():
    V, F = _meshes.icosphere(1, radius=10.0)
    with pytest.raises(ValueError, match="--edge: expected a target edge length of 0.2-20 mm, got 50"):
        tetrahedralize(V, F, np.zeros(F.shape[0], np.int64), 50.0)


def test_the_shell_keeps_its_surface_and_volume(shell):
    from meshrecon.geometry import enclosed_volume
    from meshrecon.volume import FACET_TAGS

    V, F, mesh, _ = shell
    np.testing.assert_array_equal(mesh.X[mesh.surface_nodes], V)  # every surface vertex is a node, unmoved
    q = tet_quality(mesh.X, mesh.T)
    assert q["inverted"] == 0 and q["min_dihedral_deg"] > 10.0
    assert q["volume_ml"] == pytest.approx(enclosed_volume(V, F) / 1000.0, rel=1e-9)
    assert set(np.unique(mesh.facet_tags)) == set(FACET_TAGS.values())
