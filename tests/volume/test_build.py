"""Volumetric meshes: the Laplace solver against a manufactured solution, the coordinates and
fibres against the analytic shell, and ``meshrecon volume`` on a fit end to end (files read back)."""

import json
import os

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.volume import (  # noqa: E402
    FACET_TAGS,
    CanonicalFrame,
    element_gradients,
    helix_angles,
    ldrb_fibres,
    local_frames,
    solve_laplace,
    tet_quality,
    tetrahedralize,
    ventricular_coordinates,
)
from meshrecon.volume.phantom import SHELL  # noqa: E402

from _cli import LABELS, SAMPLES, entries, one_line_error, run  # noqa: E402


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


@pytest.fixture(scope="module")
def shell():
    V, F, tags = SHELL.surface(1.5)
    mesh = tetrahedralize(V, F, tags, 1.5, threads=1)
    coords = ventricular_coordinates(mesh, CanonicalFrame(np.eye(3), 1.0, np.zeros(3)))
    return V, F, mesh, coords


def test_the_shell_keeps_its_surface_and_volume(shell):
    from meshrecon.geometry import enclosed_volume

    V, F, mesh, _ = shell
    np.testing.assert_array_equal(mesh.X[mesh.surface_nodes], V)  # every surface vertex is a node, unmoved
    q = tet_quality(mesh.X, mesh.T)
    assert q["inverted"] == 0 and q["min_dihedral_deg"] > 10.0
    assert q["volume_ml"] == pytest.approx(enclosed_volume(V, F) / 1000.0, rel=1e-9)
    assert set(np.unique(mesh.facet_tags)) == set(FACET_TAGS.values())


def test_transmural_coordinate_and_helix_angle_against_the_analytic_shell(shell):
    """The confocal spheroidal shell's exact transmural field (see meshrecon.volume.phantom): measured
    RMS 0.0021 (the issue's floor 0.02); the rule's helix angle (60 to -60 degrees) against
    the exact local frames, away from the base and the apex: 1.04 degrees RMS (the issue's floor 3)."""
    _, _, mesh, c = shell
    err = c.transmural - SHELL.transmural(mesh.X)
    rms = float(np.sqrt(np.mean(err**2)))
    assert rms < 0.0025 and np.abs(err).max() < 0.025, (rms, np.abs(err).max())  # measured 0.0021, 0.0201
    assert c.transmural.min() == 0.0 and c.transmural.max() == 1.0
    fib = ldrb_fibres(c.grad_transmural, c.grad_apicobasal, c.transmural[mesh.T].mean(axis=1))
    C = mesh.X[mesh.T].mean(axis=1)
    e_c, e_l, e_t = SHELL.local_frames(C)
    p = SHELL.transmural(C)
    want = 60.0 * (1 - p) - 60.0 * p
    got = helix_angles(fib.f, e_c, e_l)
    away = (C[:, 2] < -5.0) & (np.hypot(C[:, 0], C[:, 1]) > 5.0)
    e = (got - want + 90.0) % 180.0 - 90.0
    helix_rms = float(np.sqrt(np.mean(e[away] ** 2)))
    assert helix_rms < 1.2, helix_rms  # measured 1.04
    # apicobasal: 0 at the apex, 1 on the base, rising from the apex to the base at every depth
    assert c.apicobasal[c.apex_nodes].max() == 0.0 and c.apicobasal[mesh.facet_nodes(FACET_TAGS["base"])].min() == 1.0
    # the normalised height: 0 at the epicardial apex, 1 on the base plane, linear in z between
    np.testing.assert_allclose(c.height, 1.0 - mesh.X[:, 2] / mesh.X[:, 2].min(), atol=1e-12)
    bins = np.digitize(mesh.X[:, 2], np.linspace(mesh.X[:, 2].min(), 0.0, 11))
    means = [c.apicobasal[bins == b].mean() for b in np.unique(bins)]
    assert np.all(np.diff(means) > 0), means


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


def _read_carp(folder, name="myocardium"):
    """A small reader of the openCARP files: counts and arrays."""
    def lines(ext):
        with open(os.path.join(folder, f"{name}.{ext}"), encoding="ascii") as fh:
            return fh.read().splitlines()

    pts = lines("pts")
    X = np.loadtxt(pts[1:])
    assert int(pts[0]) == X.shape[0]
    elem = lines("elem")
    assert int(elem[0]) == len(elem) - 1 and all(ln.startswith("Tt ") for ln in elem[1:])
    E = np.array([ln.split()[1:] for ln in elem[1:]], dtype=np.int64)
    lon = lines("lon")
    assert lon[0].strip() == "2"
    L = np.loadtxt(lon[1:])
    return X, E, L


@pytest.mark.slow
def test_meshrecon_volume_on_a_fit_end_to_end(tmp_path, capsys):
    """~1.5 mm edges, zero inverted tets, min dihedral >= 10 degrees, the surface's volume, and every file
    read back: meshio (VTU, XDMF) and the openCARP reader (counts agree)."""
    import meshio

    rc, _, err = run(["fit", SAMPLES["ed_sax"], *LABELS, "--out", tmp_path / "fit"], capsys)
    assert rc == 0, err
    rc, out, err = run(["volume", tmp_path / "fit", "--out", tmp_path / "vol", "--format", "all"], capsys)
    assert rc == 0, err
    assert "tetrahedra" in out and "min dihedral" in out
    rep = json.loads((tmp_path / "vol" / "volume.json").read_text())
    q = rep["quality"]
    assert q["inverted"] == 0 and q["min_dihedral_deg"] >= 10.0 and q["dihedral_deg_p1"] > 15.0
    assert abs(rep["volume_error_pct"]) < 0.5 and 1.3 < q["edge_mm_mean"] < 2.3
    assert 60_000 < q["tets"] < 300_000 and set(rep["seconds"]) >= {"meshing", "laplace", "fibres", "writing"}
    vtu = meshio.read(tmp_path / "vol" / "myocardium.vtu")
    assert vtu.cells[0].type == "tetra" and vtu.cells[0].data.shape[0] == q["tets"]
    assert {"fibre", "sheet", "sheet_normal", "aha", "helix_deg"} <= set(vtu.cell_data)
    assert {"transmural", "apicobasal", "height", "circumferential_deg"} <= set(vtu.point_data)
    assert set(np.unique(vtu.cell_data["aha"][0])) == set(range(1, 18))
    try:  # pyvista (VTK) reads the same file, when it is installed (it is not a dependency)
        import pyvista
    except ImportError:
        pyvista = None
    if pyvista is not None:
        grid = pyvista.read(tmp_path / "vol" / "myocardium.vtu")
        assert grid.n_cells == q["tets"] and grid.n_points == q["nodes"] and "fibre" in grid.cell_data
    xdmf = meshio.read(tmp_path / "vol" / "myocardium.xdmf")
    np.testing.assert_allclose(xdmf.points, vtu.points)
    facets = meshio.read(tmp_path / "vol" / "myocardium_facets.vtu")
    assert set(np.unique(facets.cell_data["facet_tag"][0])) == {1, 2, 3}
    X, E, L = _read_carp(tmp_path / "vol")
    assert X.shape == vtu.points.shape and E.shape == (q["tets"], 5) and L.shape == (q["tets"], 6)
    np.testing.assert_allclose(X / 1000.0, vtu.points, atol=1e-6)  # openCARP in micrometres
    np.testing.assert_allclose(L[:, :3], vtu.cell_data["fibre"][0], atol=1e-6)
    for tag in ("endocardium", "epicardium", "base"):
        vtx = (tmp_path / "vol" / f"myocardium_{tag}.vtx").read_text().split()
        assert int(vtx[0]) == len(vtx) - 2 and vtx[1] == "intra"
    assert entries(tmp_path) == ["fit", "vol"]


def test_volume_refusals_write_nothing(tmp_path, capsys):
    from meshrecon.io.meshes import write_mesh
    from meshrecon.lv.template import lv_template

    t = lv_template(800)
    write_mesh(tmp_path / "plain.obj", t.V, t.F)
    write_mesh(tmp_path / "t.ply", t.V, t.F, {"region": t.vertex_regions})
    (tmp_path / "empty").mkdir()
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "cycle.npz").write_bytes(b"not a zip")
    for argv, msg in (([tmp_path / "plain.obj"], "has no vertex 'region' property"),
                      ([tmp_path / "missing"], "missing: no such fit folder, cycle folder or mesh file"),
                      ([tmp_path / "empty"], "expected a fit folder (mesh.ply, params.npz) or a cycle folder"),
                      ([tmp_path / "bad"], "cycle.npz: expected the cycle.npz of meshrecon cycle"),
                      ([tmp_path / "t.ply", "--edge", "0.01"], "--edge: expected a target edge length of 0.2-20 mm"),
                      ([tmp_path / "t.ply", "--alpha-endo", "100"], "--alpha-endo: expected an angle in degrees"),
                      ([tmp_path / "t.ply", "--exclude-frames", "3"], "--exclude-frames: " + str(tmp_path / "t.ply")
                       + " is not a cycle folder")):
        rc, _, err = run(["volume", *argv, "--out", tmp_path / "o"], capsys)
        assert rc == 2 and msg in one_line_error(err, "volume"), (argv, err)
    with pytest.raises(SystemExit):  # argparse's own refusal of an unknown format
        run(["volume", tmp_path / "t.ply", "--out", tmp_path / "o", "--format", "stl"], capsys)
    assert "invalid choice: 'stl'" in capsys.readouterr().err
    assert sorted(entries(tmp_path)) == ["bad", "empty", "plain.obj", "t.ply"]


def test_a_template_mesh_without_a_pose_gets_a_frame_from_its_base(tmp_path, capsys):
    from meshrecon.io.meshes import write_mesh
    from meshrecon.lv.template import lv_template

    t = lv_template(800)
    write_mesh(tmp_path / "t.ply", t.V, t.F, {"region": t.vertex_regions})
    rc, out, err = run(["volume", tmp_path / "t.ply", "--out", tmp_path / "v", "--edge", "3", "--fibres", "none"],
                       capsys)
    assert rc == 0, err
    rep = json.loads((tmp_path / "v" / "volume.json").read_text())
    assert rep["fibres"] is None and "septum is unknown" in rep["notes"][0]
    assert rep["quality"]["inverted"] == 0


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
