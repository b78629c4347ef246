"""meshrecon render: Open3D, the matplotlib fallback, errors."""

import pytest

from meshrecon.cli import main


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
