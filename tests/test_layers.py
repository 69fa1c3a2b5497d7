"""The layers and the import graph: `collision` <- `planners` <- `experiments`, no cycles.

The graph is read from the source with `ast` (every import, also those inside functions), so
a lazy import that closes a cycle counts too. Run alone: `python -m pytest tests/test_layers.py`.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("collision", "planners", "experiments")


def _module(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _type_checking_only(tree: ast.AST) -> set[int]:
    """ids of the import nodes under `if TYPE_CHECKING:` (never run: not an import edge)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            out.update(id(n) for b in node.body for n in ast.walk(b))
    return out


def import_graph() -> dict[str, set[str]]:
    """module -> the project modules it imports, at the top or inside functions (an imported
    name that is a module counts as that module, else as the module it comes from); imports
    only for type checkers do not count."""
    files = {_module(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for mod, path in files.items():
        is_pkg = path.name == "__init__.py"
        deps: set[str] = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        typing_only = _type_checking_only(tree)
        for node in ast.walk(tree):
            if id(node) in typing_only:
                continue
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = mod.split(".") if is_pkg else mod.split(".")[:-1]
                    anchor = anchor[: len(anchor) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                names = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names
                ]
            else:
                continue
            deps.update(n for n in names if n in files and n != mod)
        graph[mod] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _is_package_init_edge(a: str, b: str) -> bool:
    """A package's __init__ re-exporting its own submodule (`planners` -> `planners.race`) is
    not a cycle at import time: the submodule's own imports run first."""
    return b.startswith(a + ".")


def test_lower_layers_never_import_upper_ones():
    graph = import_graph()
    bad = [
        (m, d)
        for m, deps in graph.items()
        for d in deps
        if (m.split(".")[0], d.split(".")[0])
        in {("collision", "planners"), ("collision", "experiments"), ("planners", "experiments")}
    ]
    assert not bad, bad


def test_no_import_cycles():
    graph = import_graph()
    graph = {m: {d for d in deps if not _is_package_init_edge(m, d)} for m, deps in graph.items()}
    assert not cycles(graph)


def test_the_cycle_check_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c"]]


@pytest.mark.parametrize(
    "module",
    ["collision", "planners", "planners.race", "planners.settings", "planners.motion.trajectory"],
)
@pytest.mark.integration
def test_importing_a_lower_layer_loads_no_experiments_module(module):
    code = (
        f"import sys, {module}; bad = [m for m in sys.modules if m == 'experiments' or "
        "m.startswith('experiments.')]; print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert r.returncode == 0, r.stdout + r.stderr


# What the library must not load on import (issue 18, item 5): each command imports what it
# uses. numba stays (collision's kernel is compiled); scipy's splines load where splines are built.
HEAVY = ("pybullet", "casadi", "fastapi", "dask", "pandas", "matplotlib", "scipy.interpolate")
LIGHT = ("collision", "planners", "planners.settings", "experiments")
LIGHT += ("experiments.tracks", "experiments.settings", "planners.motion", "experiments.flight")
LIGHT += ("experiments.flight.settings", "planners.motion.settings")


@pytest.mark.parametrize("module", LIGHT)
@pytest.mark.integration
def test_importing_the_library_loads_no_heavy_dependency(module):
    code = (
        f"import sys, {module}; heavy = {HEAVY!r}; "
        "bad = [m for m in sys.modules if m.split('.')[0] in heavy or m in heavy]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120
    )
    assert r.returncode == 0, f"import {module} loaded {r.stdout.strip()} {r.stderr}"


def test_every_module_imports():
    skip = {"experiments.cli.__main__"}  # runs the command line when imported
    for mod in sorted(import_graph()):
        if mod not in skip:
            importlib.import_module(mod)


@pytest.mark.parametrize("package", PACKAGES)
def test_package_api_is_explicit_and_resolves(package):
    pkg = importlib.import_module(package)
    assert pkg.__doc__ and len(pkg.__doc__.splitlines()) > 1
    assert pkg.__all__ and len(set(pkg.__all__)) == len(pkg.__all__)
    for name in pkg.__all__:
        assert getattr(pkg, name) is not None, name
