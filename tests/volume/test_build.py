"""Building a fit's volumetric mesh: a template mesh without a pose gets its frame from its base."""

import json

import numpy as np
import pytest

gmsh = pytest.importorskip("gmsh", reason="the volume extra (gmsh) is not installed")

from meshrecon.volume import CanonicalFrame, tetrahedralize, ventricular_coordinates  # noqa: E402
from meshrecon.volume.phantom import SHELL  # noqa: E402

from _cli import run


def _cube(n):
    from skfem import MeshTet

    g = np.linspace(0.0, 1.0, n + 1)
    m = MeshTet.init_tensor(g, g, g)
    return m.p.T.copy(), m.t.T.copy(), m.boundary_nodes()


@pytest.fixture(scope="module")
def shell():
    V, F, tags = SHELL.surface(1.5)
    mesh = tetrahedralize(V, F, tags, 1.5, threads=1)
    coords = ventricular_coordinates(mesh, CanonicalFrame(np.eye(3), 1.0, np.zeros(3)))
    return V, F, mesh, coords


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


