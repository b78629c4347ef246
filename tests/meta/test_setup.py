"""The newcomer's set-up: what the README's two commands rely on, checked from inside the suite.

CI itself runs them in a fresh virtual environment (``.ci/run``); these tests check the pieces
that made a fresh install fail before: undeclared imports, untrue version floors, and
third-party pytest plugins that stop pytest from starting.
"""

import ast
import configparser
import os
import re
import subprocess
import sys
from _paths import ROOT, TESTS

#: import name -> distribution name, where they differ
DIST = {"igl": "libigl", "skimage": "scikit-image", "mpl_toolkits": "matplotlib", "distributed": "dask",
        "skfem": "scikit-fem"}
#: import name -> the extra that declares it (imported only by the feature, with an ImportError naming the extra)
EXTRAS = {"gmsh": "volume"}
#: imported only when present, with the feature they enable left out otherwise
OPTIONAL = {"pyarrow", "pyvista"}
STDLIB = set(sys.stdlib_module_names)


def _requirements(section="options", key="install_requires"):
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(ROOT, "setup.cfg"))
    text = cfg[section][key]
    out = {}
    for line in text.strip().splitlines():
        m = re.match(r"\s*([A-Za-z0-9_.\-\[\]]+?)\s*(>=\s*([0-9.]+))?\s*$", line)
        assert m, f"setup.cfg: cannot read requirement {line!r}"
        out[re.sub(r"\[.*\]", "", m.group(1)).lower()] = m.group(3)
    return out


def _imports(folder):
    names = set()
    for base, _, files in os.walk(os.path.join(ROOT, folder)):
        for f in files:
            if f.endswith(".py"):
                with open(os.path.join(base, f), encoding="utf-8") as fh:
                    tree = ast.parse(fh.read())
                for node in ast.walk(tree):
                    if isinstance(node, ast.Import):
                        names |= {a.name.split(".")[0] for a in node.names}
                    elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                        names.add(node.module.split(".")[0])
    return {n for n in names if n not in STDLIB and n not in ("meshrecon", "__future__")}


def test_every_imported_package_is_declared_with_a_floor():
    req = _requirements()
    for name in sorted(_imports("meshrecon") - OPTIONAL):
        dist = DIST.get(name, name).lower()
        where = req if name not in EXTRAS else _requirements("options.extras_require", EXTRAS[name])
        assert dist in where, f"meshrecon imports {name!r} but setup.cfg does not declare {dist!r}"
        assert where[dist], f"setup.cfg: {dist} has no version floor"
    dev = _requirements("options.extras_require", "dev")
    for name, extra in EXTRAS.items():  # the tests exercise every extra
        assert _requirements("options.extras_require", extra)[name] == dev.get(name), (name, extra)


def test_version_floors_admit_the_apis_used():
    req = _requirements()
    major = lambda v: tuple(int(x) for x in v.split(".")[:2])  # noqa: E731
    assert major(req["numpy"]) >= (2, 0)  # np.trapezoid
    assert major(req["scipy"]) >= (1, 13)  # the first SciPy built for NumPy 2
    assert major(req["open3d"]) >= (0, 19)  # the first Open3D built for NumPy 2


def test_dev_extras_cover_the_tests():
    dev = _requirements("options.extras_require", "dev")
    declared = set(_requirements()) | set(dev)
    here = TESTS
    local = {f[:-3] for f in os.listdir(here) if f.startswith("_") and f.endswith(".py")} | {"conftest"}
    for name in sorted(_imports("tests") - local - OPTIONAL):
        dist = DIST.get(name, name).lower()
        assert dist in declared, f"the tests import {name!r}; declare {dist!r} in the dev extras"


def test_pytest_starts_with_every_installed_plugin_under_warnings_as_errors():
    """Open3D brings dash, whose pytest plugin breaks newer pytest under -W error: it must stay blocked."""
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(ROOT, "setup.cfg"))
    assert "-p no:dash" in cfg["tool:pytest"]["addopts"]
    proc = subprocess.run([sys.executable, "-m", "pytest", "--co", "-q", "-W", "error", "tests/test__validate.py"],
                          cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_ci_runs_the_readme_commands_in_a_fresh_virtual_environment():
    with open(os.path.join(ROOT, ".ci", "run"), encoding="utf-8") as fh:
        ci = fh.read()
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as fh:
        readme = fh.read()
    assert "python3 -m venv" in ci and "/bin/activate" in ci
    for command in ("./setup.sh", "python3 -m pytest"):
        assert command in readme and command in ci
    steps = [ln.strip() for ln in ci.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    first = [next(i for i, ln in enumerate(steps) if ln.startswith(c)) for c in ("python3 -m venv", "./setup.sh",
                                                                                "python3 -m pytest")]
    assert first == sorted(first), steps
