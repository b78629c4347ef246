"""The package's shape, from its own source: no module over 400 lines, a mirror test file for every
module, no import circle, and no import from a lower layer to a higher one (but the version).

Run alone (``python -m pytest tests/meta/test_architecture.py -q``) it prints nothing on success; its
failures name the modules and the imports."""

import ast
import os

from _paths import ROOT

PACKAGE = os.path.join(ROOT, "meshrecon")
MAX_LINES = 400
#: The layers, from the ground up: a module may import its own layer and those below.
LAYERS = (("_validate", "testing"), ("io", "geometry"), ("ghd", "dvs"), ("lv", "viz"), ("fitting",), ("cycle",),
          ("biv",), ("evaluation",), ("report",), ("outputs",), ("volume",), ("batch",), ("cli",))


def _read(path: str) -> str:
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def _modules() -> dict:
    """``{dotted name: path}`` of every Python module of the package."""
    out = {}
    for folder, _, files in os.walk(PACKAGE):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".")
                out[rel[: -len(".__init__")] if rel.endswith(".__init__") else rel] = path
    return out


def _imports(name: str, path: str, modules: dict, top_level_only: bool):
    """``(target module, imported names, line)`` of every import of the package's own modules in ``path``."""
    tree = ast.parse(_read(path))
    package = name.split(".") if path.endswith("__init__.py") else name.split(".")[:-1]
    nodes = tree.body if top_level_only else ast.walk(tree)
    for n in nodes:
        if isinstance(n, ast.ImportFrom):
            base = ".".join(package[: len(package) - n.level + 1] + [n.module] if n.level and n.module
                            else package[: len(package) - n.level + 1]) if n.level else n.module
            for a in n.names:
                target = f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                if target in modules:
                    yield target, a.name, n.lineno
        elif isinstance(n, ast.Import):
            for a in n.names:
                if a.name in modules:
                    yield a.name, None, n.lineno


def _layer(name: str):
    parts = name.split(".")
    if len(parts) == 1:
        return None
    return next(i for i, group in enumerate(LAYERS) if parts[1] in group)


def test_no_module_is_over_400_lines():
    long = {n: _read(p).count("\n") for n, p in _modules().items()}
    assert not {n: k for n, k in long.items() if k > MAX_LINES}


def test_every_module_has_a_mirror_test_file():
    missing = []
    for name, path in _modules().items():
        if os.path.basename(path) in ("__init__.py", "__main__.py"):
            continue
        parts = name.split(".")[1:]
        test = os.path.join(ROOT, "tests", *parts[:-1], f"test_{parts[-1]}.py")
        if not os.path.isfile(test):
            missing.append(os.path.relpath(test, ROOT))
    assert not missing


def test_every_module_sits_in_a_layer():
    assert all(_layer(n) is not None for n in _modules() if n.count(".") >= 1 and n.split(".")[1] != "__main__")


def test_no_import_from_a_lower_layer_to_a_higher_one():
    modules = _modules()
    up = []
    for name, path in modules.items():
        if name.count(".") < 1 or name.split(".")[1] == "__main__":
            continue
        for target, what, line in _imports(name, path, modules, top_level_only=False):
            if target == "meshrecon":
                if what != "__version__":
                    up.append(f"{name}:{line} imports {what} from the top level")
                continue
            if _layer(target) > _layer(name):
                up.append(f"{name}:{line} -> {target}")
    assert not up


def test_no_import_circle():
    """Between the modules' top-level imports (a package's ``__init__`` counts as a module)."""
    modules = _modules()
    graph = {n: sorted({t for t, _, _ in _imports(n, p, modules, top_level_only=True)} - {n}) for n, p in modules.items()}
    # Tarjan's strongly connected components
    index, low, stack, on, circles, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                circles.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    assert not circles
