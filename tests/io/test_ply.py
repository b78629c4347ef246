"""PLY: exact round trips with vertex attributes, ASCII and big-endian files, truncated files."""

import numpy as np
import open3d as o3d
import igl
import pytest

import _meshes
from meshrecon.io.meshes import read_mesh, write_mesh


def _write(tmp_path, t, ext):
    p = tmp_path / f"x.{ext}"
    write_mesh(p, t.V, t.F)
    return p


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


def test_truncated_binary_ply(tmp_path, mesh):
    V, F = mesh
    p = tmp_path / "m.ply"
    write_mesh(p, V, F)
    data = p.read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[: len(data) - 40])
    with pytest.raises(ValueError, match="truncated"):
        read_mesh(tmp_path / "cut.ply")
