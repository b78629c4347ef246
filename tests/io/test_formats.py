"""STL and OBJ: merged corners, slashes, negative indices and extras."""

import numpy as np
import open3d as o3d
import pytest

from meshrecon.io.meshes import read_mesh, write_mesh


@pytest.fixture
def mesh(template_small):
    return template_small.V, template_small.F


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
