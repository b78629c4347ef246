"""The tetrahedral mesh moved with the surface through a cycle: one connectivity."""

import json

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from _cli import LABELS, SAMPLES, run  # noqa: E402


@pytest.mark.slow
def test_meshrecon_volume_of_a_cycle_keeps_one_connectivity(tmp_path, capsys):
    """A cycle folder: the ED tetrahedra moved through every frame (harmonic extension), every
    tetrahedron positive in every frame, one connectivity, the frames' VTUs and the .pvd series."""
    import meshio

    rc, _, err = run(["cycle", SAMPLES["cine_sax"], *LABELS, "--frames", "0:5:2", "--no-animation", "--quiet",
                      "--out", tmp_path / "cyc"], capsys)
    assert rc == 0, err
    rc, out, err = run(["volume", tmp_path / "cyc", "--out", tmp_path / "vol", "--edge", "2.5"], capsys)
    assert rc == 0, err
    assert "3 frames with one connectivity (reference: ED frame 0)" in out
    rep = json.loads((tmp_path / "vol" / "volume.json").read_text())
    c = rep["cycle"]
    assert c["frames"] == [0, 2, 4] and c["inverted"] == 0 and c["smallest_tet_volume_mm3"] > 0
    with np.load(tmp_path / "vol" / "cycle_volume.npz") as z:
        nodes, tets = z["nodes"], z["tets"]
    assert nodes.shape == (3, rep["quality"]["nodes"], 3) and tets.shape == (rep["quality"]["tets"], 4)
    from meshrecon.volume.tetmesh import tet_volumes

    for k, frame in enumerate(c["frames"]):
        v = tet_volumes(nodes[k], tets)
        assert v.min() > 0 and v.min() == pytest.approx(c["per_frame"][k]["min_tet_volume_mm3"])
        m = meshio.read(tmp_path / "vol" / "frames" / f"myocardium_{frame:03d}.vtu")
        np.testing.assert_array_equal(m.cells[0].data, tets)  # one connectivity
        np.testing.assert_allclose(m.points, nodes[k])
        np.testing.assert_allclose(m.point_data["displacement"], nodes[k] - nodes[0], atol=1e-9)
        np.testing.assert_allclose(np.linalg.norm(m.cell_data["fibre"][0], axis=1), 1.0, atol=1e-9)
    # the surface nodes follow each frame's fitted surface (the reference's subdivision of that frame's mesh)
    from meshrecon.io.meshes import read_mesh
    from meshrecon.volume.tetmesh import subdivide

    with np.load(tmp_path / "vol" / "cycle_volume.npz") as z:
        surface_nodes, levels = z["surface_nodes"], int(z["levels"])
    es = read_mesh(tmp_path / "cyc" / "frames" / "mesh_004.ply")
    np.testing.assert_allclose(nodes[2][surface_nodes], subdivide(es.V, es.F, levels)[0], atol=1e-9)
    ref = (tmp_path / "vol" / "myocardium.pvd").read_text()
    assert ref.count("<DataSet ") == 3 and 'file="frames/myocardium_004.vtu"' in ref
    # a frame whose surface crosses itself is refused by name before any meshing; --exclude-frames leaves it out
    with np.load(tmp_path / "cyc" / "cycle.npz") as z:
        data = dict(z)
    V = data["vertices"][1]
    far = np.argmax(V[:, 2])
    V[far] += 60.0 * (V.mean(axis=0) - V[far]) / np.linalg.norm(V.mean(axis=0) - V[far])  # through the cavity
    np.savez(tmp_path / "cyc" / "cycle.npz", **data)
    rc, _, err = run(["volume", tmp_path / "cyc", "--out", tmp_path / "vol2", "--edge", "2.5"], capsys)
    assert rc == 2 and "the fitted surface intersects itself in frame(s) 2 (" in err, err
    assert "Leave them out with --exclude-frames 2" in err
    for bad, msg in ((["0"], "0 is the end-diastolic frame"), (["7"], "7 not among the cycle's frames (0..4)"),
                     (["2", "4"], "leaves 1 frame(s); a cycle needs at least two")):
        rc, _, err = run(["volume", tmp_path / "cyc", "--out", tmp_path / "vol2", "--exclude-frames", *bad], capsys)
        assert rc == 2 and f"--exclude-frames: {msg}" in err, err
    rc, out, err = run(["volume", tmp_path / "cyc", "--out", tmp_path / "vol2", "--edge", "2.5", "--fibres", "none",
                        "--exclude-frames", "2"], capsys)
    assert rc == 0 and "2 frames with one connectivity" in out, err
    assert not (tmp_path / "vol2" / "frames" / "myocardium_002.vtu").exists()


def _tets(seed=0, n=40):
    from scipy.spatial import Delaunay

    X = np.random.default_rng(seed).normal(size=(n, 3)) * 10.0
    return X, Delaunay(X).simplices.astype(np.int64)


def test_the_stiffened_laplacian_is_the_plain_stiffness_at_exponent_zero():
    from meshrecon.volume.laplace import stiffness
    from meshrecon.volume.motion import stiffened_laplacian

    X, T = _tets()
    K0 = stiffened_laplacian(X, T, 0.0).toarray()
    assert np.allclose(K0, stiffness(X, T).toarray(), rtol=1e-10, atol=1e-10 * np.abs(K0).max())


def test_the_stiffened_laplacian_weights_each_element_by_its_inverse_volume():
    """Symmetric, zero on constants; its energy of a field is the sum of the elements' plain energies, each
    weighted by ``mean(vol) / vol_e``."""
    from meshrecon.volume.motion import stiffened_laplacian
    from meshrecon.volume.tetmesh import tet_volumes

    X, T = _tets(1)
    K = stiffened_laplacian(X, T).toarray()
    assert np.allclose(K, K.T) and np.allclose(K @ np.ones(len(X)), 0.0, atol=1e-9 * np.abs(K).max())
    u = np.random.default_rng(2).normal(size=len(X))
    vol = np.abs(tet_volumes(X, T))
    energy = 0.0
    for e, t in enumerate(T):
        D = (X[t[1:]] - X[t[0]]).T
        G = np.vstack([-np.linalg.inv(D).sum(axis=0), np.linalg.inv(D)])
        grad = G.T @ u[t]
        energy += vol.mean() / vol[e] * vol[e] * grad @ grad
    assert u @ K @ u == pytest.approx(energy, rel=1e-9)
