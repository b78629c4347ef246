import numpy as np
import pytest

import _meshes
from meshrecon.geometry.topology import mesh_report, oriented_closed_mesh


def test_sphere_and_torus_genus():
    r = mesh_report(*_meshes.icosphere(2))
    assert r.closed and r.manifold and r.watertight and r.genus == 0 and r.n_components == 1
    t = mesh_report(*_meshes.torus())
    assert t.watertight and t.genus == 1


def test_open_mesh_counts_boundary_edges():
    V, F = _meshes.icosphere(1)
    r = mesh_report(V, F[1:])
    assert not r.closed and r.n_boundary_edges == 3 and r.genus is None


def test_two_components():
    V, F = _meshes.tetrahedron()
    r = mesh_report(np.vstack([V, V + 5]), np.vstack([F, F + 4]))
    assert r.n_components == 2 and r.genus == 0


def test_nonmanifold_edge_and_vertex():
    V, F = _meshes.tetrahedron()
    # three triangles on edge (0, 1)
    Fe = np.vstack([F, [[0, 1, 4]]])
    Ve = np.vstack([V, [[0.5, -1.0, 0.2]]])
    assert mesh_report(Ve, Fe).n_nonmanifold_edges == 1
    # two tetrahedra sharing only vertex 0
    V2 = np.vstack([V, -V[1:]])
    F2 = np.vstack([F, np.where(F == 0, 0, F + 3)[:, ::-1]])
    r = mesh_report(V2, F2)
    assert r.n_nonmanifold_edges == 0 and r.n_nonmanifold_vertices == 1 and not r.manifold


def test_orientation_checks_and_flip():
    V, F = _meshes.icosphere(1)
    V2, F2, notes = oriented_closed_mesh(V, F[:, ::-1], "inward")
    assert notes and "flipped" in notes[0]
    assert mesh_report(V2, F2).signed_volume > 0
    bad = F.copy()
    bad[0] = bad[0, ::-1]
    with pytest.raises(ValueError, match="inconsistently oriented"):
        oriented_closed_mesh(V, bad, "one-flipped")


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda V, F: (V, F[1:]), "not closed"),
        (lambda V, F: (np.vstack([V, [[9.0, 9, 9]]]), F), "unreferenced"),
        (lambda V, F: (V, np.vstack([F, F[:1]])), "duplicate faces"),
        (lambda V, F: (V, np.vstack([F[1:], [[F[0, 0], F[0, 0], F[0, 1]]]])), "degenerate"),
    ],
    ids=["hole", "unreferenced", "duplicate", "degenerate"],
)
def test_invalid_surfaces_are_refused_with_the_reason(mutate, message):
    V, F = mutate(*_meshes.icosphere(1))
    with pytest.raises(ValueError, match=message):
        oriented_closed_mesh(V, F, "broken")


def test_report_as_dict_has_derived_flags():
    d = mesh_report(*_meshes.unit_cube()).as_dict()
    assert d["watertight"] and d["genus"] == 0 and d["signed_volume"] == pytest.approx(1.0)
