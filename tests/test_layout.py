"""The package's layout by product: no import cycle (imports inside functions count), and no import from a lower
layer up to a higher one. Read from the source with ``ast``; nothing is imported."""

from __future__ import annotations

import ast
from pathlib import Path

from conftest import ROOT

PACKAGE = ROOT / "graspkit"
#: The layers, lowest first; a module may import its own layer and the ones below. ``graspkit`` (the lazy public
#: API) imports nothing by statement.
LAYERS = [
    ["graspkit", "graspkit.errors", "graspkit._deps", "graspkit.cache"],
    ["graspkit.geometry"],
    ["graspkit.hand", "graspkit.nn"],
    ["graspkit.metrics", "graspkit.samples"],
    ["graspkit.grasp"],
    ["graspkit.deform"],
    ["graspkit.io", "graspkit.run"],
    ["graspkit.cli", "graspkit.__main__"],
]


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the graspkit modules it imports (at the top, inside functions, under TYPE_CHECKING)."""
    mods = _modules()
    graph = {}
    for name, path in mods.items():
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        out = set()
        for node in ast.walk(ast.parse(path.read_text())):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            out |= {t for t in targets if t in mods and t != name}
        graph[name] = out
    return graph


def layer_of(module: str) -> int:
    best = None
    for i, layer in enumerate(LAYERS):
        for prefix in layer:
            if module == prefix or module.startswith(prefix + "."):
                if best is None or len(prefix) > best[1]:
                    best = (i, len(prefix))
    assert best is not None, f"{module} is in no layer of tests/test_layout.py"
    return best[0]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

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
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_package_has_no_import_cycle():
    assert cycles(import_graph()) == []


def test_no_module_imports_a_higher_layer():
    up = [(a, b) for a, deps in import_graph().items() for b in deps if layer_of(b) > layer_of(a)]
    assert up == []


def test_the_checks_can_fail():
    """A cycle and an upward import, made up, are found."""
    assert cycles({"a": {"b"}, "b": {"a"}, "c": set()}) == [["a", "b"]]
    assert layer_of("graspkit.geometry.meshio") < layer_of("graspkit.grasp.closing") < layer_of("graspkit.cli.sample")


def test_the_library_never_imports_typer():
    for name, path in _modules().items():
        if name.startswith("graspkit.cli"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                names = [a.name for a in node.names] if isinstance(node, ast.Import) else [node.module or ""]
                assert not any(n.split(".")[0] in ("typer", "click", "rich") for n in names), (name, names)
