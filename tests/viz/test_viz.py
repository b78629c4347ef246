


PNG = b"\x89PNG\r\n\x1a\n"


def _png(path):
    with open(path, "rb") as fh:
        data = fh.read()
    assert data[:8] == PNG and len(data) > 3000
    return data


def test_import_meshrecon_does_not_load_plotting():
    import subprocess
    import sys

    code = "import sys, meshrecon; print(any(m in sys.modules for m in ('matplotlib', 'plotly', 'open3d')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
