"""The command line's entry: version, help, the console script."""

import os
import subprocess
import sys

import numpy as np
import pytest

from meshrecon.cli import main
from meshrecon.io.meshes import read_mesh


def test_version_and_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert capsys.readouterr().out.startswith("meshrecon ")
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "template" in capsys.readouterr().out
    assert main([]) == 2


def test_console_entry_point_runs(tmp_path):
    exe = os.path.join(os.path.dirname(sys.executable), "meshrecon")
    cmd = [exe] if os.path.exists(exe) else [sys.executable, "-m", "meshrecon"]
    r = subprocess.run(cmd + ["template", "--faces", "800", "--out", str(tmp_path / "t.off")],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert "GAR" in r.stdout
    assert np.isfinite(read_mesh(tmp_path / "t.off").V).all()
