import json


from meshrecon.cli import main
from meshrecon.io.meshes import read_mesh
from meshrecon.geometry.topology import mesh_report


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


