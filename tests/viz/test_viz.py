"""The viz package is imported on use: ``import meshrecon`` loads no plotting library."""


def test_import_meshrecon_does_not_load_plotting():
    import subprocess
    import sys

    code = "import sys, meshrecon; print(any(m in sys.modules for m in ('matplotlib', 'plotly', 'open3d')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "False"
