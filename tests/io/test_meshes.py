import numpy as np
import open3d as o3d
import igl
import pytest

import _meshes
from meshrecon.io.meshes import read_mesh, write_mesh


@pytest.fixture
def mesh(template_small):
    return template_small.V, template_small.F


@pytest.mark.parametrize("ext", ["ply", "obj", "off"])
def test_exact_round_trip_keeps_vertex_order(tmp_path, mesh, ext):
    V, F = mesh
    p = tmp_path / f"m.{ext}"
    write_mesh(p, V, F)
    m = read_mesh(p)
    np.testing.assert_array_equal(m.V, V)
    np.testing.assert_array_equal(m.F, F)


def test_ply_keeps_vertex_attributes_and_is_readable_by_open3d_and_libigl(tmp_path, template_small):
    t = template_small
    p = tmp_path / "m.ply"
    write_mesh(p, t.V, t.F, {"region": t.vertex_regions, "thickness": np.linspace(0, 1, t.n_vertices)})
    m = read_mesh(p)
    np.testing.assert_array_equal(m.vertex_attributes["region"], t.vertex_regions)
    np.testing.assert_allclose(m.vertex_attributes["thickness"], np.linspace(0, 1, t.n_vertices))
    o = o3d.io.read_triangle_mesh(str(p))
    np.testing.assert_array_equal(np.asarray(o.vertices), t.V)
    np.testing.assert_array_equal(np.asarray(o.triangles), t.F)
    Vi, Fi = igl.read_triangle_mesh(str(_write(tmp_path, t, "off")))
    np.testing.assert_allclose(Vi, t.V)
    np.testing.assert_array_equal(Fi, t.F)


def _write(tmp_path, t, ext):
    p = tmp_path / f"x.{ext}"
    write_mesh(p, t.V, t.F)
    return p


def test_reads_ascii_and_big_endian_ply_written_by_open3d(tmp_path, template_small):
    t = template_small
    o = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(t.V), o3d.utility.Vector3iVector(t.F))
    p = str(tmp_path / "o3d_ascii.ply")
    assert o3d.io.write_triangle_mesh(p, o, write_ascii=True)
    m = read_mesh(p)
    np.testing.assert_allclose(m.V, t.V, atol=1e-4)
    np.testing.assert_array_equal(m.F, t.F)
    be = tmp_path / "be.ply"
    header = ("ply\nformat binary_big_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
              "property float z\nelement face 4\nproperty list uchar int vertex_indices\nend_header\n")
    V, F = _meshes.tetrahedron()
    body = V.astype(">f4").tobytes() + b"".join(b"\x03" + f.astype(">i4").tobytes() for f in F)
    be.write_bytes(header.encode() + body)
    m = read_mesh(be)
    np.testing.assert_array_equal(m.V, V)
    np.testing.assert_array_equal(m.F, F)


def test_stl_merges_identical_corners(tmp_path, template_small):
    t = template_small
    p = tmp_path / "m.stl"
    write_mesh(p, t.V, t.F)
    m = read_mesh(p)
    assert m.V.shape == t.V.shape and m.F.shape == t.F.shape
    # same triangles, renumbered in order of first appearance, float32 precision
    np.testing.assert_allclose(m.V[m.F], t.V[t.F], atol=1e-4)
    o = o3d.io.read_triangle_mesh(str(p))  # Open3D reads our binary STL
    assert np.asarray(o.triangles).shape == t.F.shape
    q = tmp_path / "ascii.stl"
    facets = "".join(
        "facet normal 0 0 0\nouter loop\n" + "".join(f"vertex {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in tri)
        + "endloop\nendfacet\n" for tri in t.V[t.F]
    )
    q.write_text("solid lv\n" + facets + "endsolid lv\n")
    m2 = read_mesh(q)
    assert m2.F.shape == t.F.shape and m2.V.shape == t.V.shape


def test_obj_with_slashes_negative_indices_and_extras(tmp_path):
    p = tmp_path / "m.obj"
    p.write_text("# c\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 1\n"
                 "f 1/1/1 3//1 2\nf 1 2 4\nf -4 -1 -2\nf 2 3 4\n")
    m = read_mesh(p)
    np.testing.assert_array_equal(m.F, [[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("quad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n", "only triangles"),
        ("range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", r"indices must lie in \[0, 2\]"),
        ("zero.obj", "v 0 0 0\nf 0 1 2\n", "start at 1"),
        ("nan.obj", "v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "finite"),
        ("text.obj", "v a b c\n", "expected numbers"),
        ("empty.obj", "# nothing\n", "at least one vertex"),
        ("nofaces.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "at least one face"),
        ("short.off", "OFF\n4 4 0\n0 0 0\n1 0 0\n", "truncated"),
        ("notoff.off", "PLY\n", "not an OFF"),
        ("quad.off", "OFF\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n", "only triangles"),
        ("bad.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n", "end_header"),
        ("bad.stl", "nonsense", "not an STL"),
        ("mesh.xyz", "", "unsupported mesh format"),
    ],
)
def test_bad_files_are_refused_with_a_reason(tmp_path, name, content, message):
    p = tmp_path / name
    p.write_text(content)
    with pytest.raises(ValueError, match=message):
        read_mesh(p)


def test_truncated_binary_ply(tmp_path, mesh):
    V, F = mesh
    p = tmp_path / "m.ply"
    write_mesh(p, V, F)
    data = p.read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[: len(data) - 40])
    with pytest.raises(ValueError, match="truncated"):
        read_mesh(tmp_path / "cut.ply")


def test_missing_file_and_no_overwrite(tmp_path, mesh):
    with pytest.raises(FileNotFoundError):
        read_mesh(tmp_path / "absent.ply")
    p = tmp_path / "m.obj"
    write_mesh(p, *mesh)
    with pytest.raises(FileExistsError, match="--force"):
        write_mesh(p, *mesh, force=False)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_mesh(tmp_path / "no" / "m.obj", *mesh)


def test_write_validates_before_touching_disk(tmp_path, mesh):
    V, F = mesh
    bad = F.copy()
    bad[0, 0] = V.shape[0] + 3
    with pytest.raises(ValueError, match="indices must lie in"):
        write_mesh(tmp_path / "m.ply", V, bad)
    with pytest.raises(ValueError, match="cannot store vertex attributes"):
        write_mesh(tmp_path / "m.obj", V, F, {"region": np.zeros(V.shape[0], int)})
    with pytest.raises(ValueError, match="expected shape"):
        write_mesh(tmp_path / "m.ply", V, F, {"region": np.zeros(3, int)})
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(tmp_path, mesh, monkeypatch):
    from meshrecon.io import meshes

    def boom(path, V, F, attrs):
        with open(path, "wb") as fh:
            fh.write(b"partial")
        raise OSError("disk full")

    monkeypatch.setitem(meshes._WRITERS, ".ply", boom)
    with pytest.raises(OSError, match="disk full"):
        write_mesh(tmp_path / "m.ply", *mesh)
    assert list(tmp_path.iterdir()) == []
