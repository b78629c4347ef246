import json
import os
import subprocess
import sys

import numpy as np
import pytest

from meshrecon.cli import main
from meshrecon.io.meshes import read_mesh
from meshrecon.geometry.topology import mesh_report


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith("meshrecon ")
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "template" in capsys.readouterr().out
    assert main([]) == 2


def test_template_command_writes_the_mesh_and_reports(tmp_path, capsys):
    out = tmp_path / "lv.ply"
    assert main(["template", "--faces", "2000", "--out", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    m = read_mesh(out)
    assert info["faces"] == m.F.shape[0] and info["vertices"] == m.V.shape[0]
    assert info["gar"] >= 0.95 and info["watertight"] and info["genus"] == 0
    assert "region" in m.vertex_attributes
    assert mesh_report(m.V, m.F).watertight


def test_template_refuses_to_overwrite_and_bad_counts(tmp_path, capsys):
    out = tmp_path / "lv.obj"
    assert main(["template", "--faces", "800", "--out", str(out)]) == 0
    before = out.read_bytes()
    assert main(["template", "--faces", "900", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["template", "--faces", "900", "--out", str(out), "--force"]) == 0
    assert main(["template", "--faces", "10", "--out", str(tmp_path / "x.ply")]) == 2
    assert "n_faces" in capsys.readouterr().err
    assert not (tmp_path / "x.ply").exists()
    assert main(["template", "--out", str(tmp_path / "x.vtk")]) == 2


def test_console_entry_point_runs(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "meshrecon")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "meshrecon"]
    r = subprocess.run(cmd + ["template", "--faces", "800", "--out", str(tmp_path / "t.off")],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert "GAR" in r.stdout
    assert np.isfinite(read_mesh(tmp_path / "t.off").V).all()


def test_render_command_open3d_matplotlib_and_errors(tmp_path, capsys):
    mesh = tmp_path / "lv.ply"
    assert main(["template", "--faces", "800", "--out", str(mesh)]) == 0
    out = tmp_path / "lv.png"
    assert main(["render", str(mesh), "--out", str(out), "--field", "region", "--size", "120", "100",
                 "--views", "10,-60"]) == 0
    assert "Open3D, 1 view(s) of 120 x 100" in capsys.readouterr().out
    assert out.read_bytes()[:4] == b"\x89PNG"
    mpl = tmp_path / "mpl.png"
    assert main(["render", str(mesh), "--out", str(mpl), "--backend", "matplotlib"]) == 0
    assert "matplotlib, 2 view(s)" in capsys.readouterr().out
    assert main(["render", str(mesh), "--out", str(tmp_path / "x.png"), "--field", "thickness"]) == 2
    assert "no vertex property 'thickness' (it has: region)" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["render", str(mesh), "--out", str(tmp_path / "x.png"), "--views", "up"])
    assert "expected ELEVATION,AZIMUTH" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()
