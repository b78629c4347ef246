"""meshrecon volume: a fit's tetrahedral mesh with fibres end to end (files read back), and its refusals."""

import json
import os

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")


from _cli import LABELS, SAMPLES, entries, one_line_error, run  # noqa: E402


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
