"""The layout the design promises, measured from the imports (module level and inside functions
alike): no import cycles; bsdl imports neither materials nor renderfarm, materials not
renderfarm; inside renderfarm each layer imports only the layers below it; the CLI stays thin."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("bsdl", "materials", "renderfarm")
# renderfarm's layers, lowest first; errors and versions may be imported from anywhere.
LAYERS = ("io", "scene", "frame", "farm", "checks", "viewer", "cli")
BASE = ("errors", "versions")


def _modules() -> dict[str, Path]:
    found = {}
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            found[name.removesuffix(".__init__")] = path
    return found


def _import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (a name imported from a package counts as the
    submodule when there is one, else as the package)."""
    modules = _modules()

    def known(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text())):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    mod = ".".join(base + ([node.module] if node.module else []))
                else:
                    mod = node.module or ""
                targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod for a in node.names]
            for target in targets:
                hit = known(target)
                if hit and hit != name:
                    graph[name].add(hit)
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in graph:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles() -> None:
    assert _cycles(_import_graph()) == []


def test_cycles_are_found() -> None:
    """The check itself can fail."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize(("package", "forbidden"), [("bsdl", ("materials", "renderfarm")), ("materials", ("renderfarm",))])
def test_lower_packages_do_not_import_higher_ones(package: str, forbidden: tuple[str, ...]) -> None:
    bad = {(m, t) for m, targets in _import_graph().items() if m.split(".")[0] == package
           for t in targets if t.split(".")[0] in forbidden}
    assert bad == set()


def _layer(module: str) -> int | None:
    """A renderfarm module's layer index (None for the package itself and the base modules)."""
    parts = module.split(".")
    if parts[0] != "renderfarm" or len(parts) == 1 or parts[1] in BASE:
        return None
    return LAYERS.index(parts[1])


def test_renderfarm_layers_import_only_layers_below() -> None:
    graph = _import_graph()
    assert {m.split(".")[1] for m in graph if m.startswith("renderfarm.")} <= {*LAYERS, *BASE}
    upward = {(m, t) for m, targets in graph.items() if _layer(m) is not None
              for t in targets if _layer(t) is not None and _layer(t) > _layer(m)}
    assert upward == set()
    # The base modules and the package itself import no layer: anything may import them.
    assert not {t for m in ("renderfarm", "renderfarm.errors", "renderfarm.versions") for t in graph[m]
                if _layer(t) is not None}


def test_at_most_six_modules_directly_in_renderfarm() -> None:
    assert len(list((ROOT / "renderfarm").glob("*.py"))) <= 6


def test_cli_functions_are_short() -> None:
    """No function of the CLI is longer than 60 lines (decorators included): options become a
    RenderJob, events are printed, the report becomes an exit status; the work is elsewhere."""
    tree = ast.parse((ROOT / "renderfarm" / "cli.py").read_text())
    lengths = {node.name: node.end_lineno - min([d.lineno for d in node.decorator_list] + [node.lineno]) + 1
               for node in ast.walk(tree) if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)}
    assert {name: n for name, n in lengths.items() if n > 60} == {}
