"""Each lower layer's tests use only their layer, so a failure there names that layer.

- tests/collision/: `collision` only, plus `experiments.tracks` to load the shipped tracks (the
  track files and their readers live there; the `Track` model they build is collision's).
- tests/planners/: `collision`, `planners` and the library half of `experiments`, never the
  command line, the flight or the plots (`experiments.cli`, `experiments.flight`,
  `experiments.plots`), not even as `python -m experiments.cli` in a subprocess.

Tests that need an upper layer live in tests/experiments/. Read with `ast`: every import, also
those inside functions, and every string naming a forbidden module (a `-m` argument).
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _allowed_collision(module: str) -> bool:
    top = module.split(".")[0]
    if top not in ("planners", "experiments"):
        return True
    return module == "experiments.tracks" or module.startswith("experiments.tracks.")


def _allowed_planners(module: str) -> bool:
    return not any(
        module == m or module.startswith(m + ".")
        for m in ("experiments.cli", "experiments.flight", "experiments.plots")
    )


RULES = {"collision": _allowed_collision, "planners": _allowed_planners}


def used_modules(source: str) -> list[tuple[int, str]]:
    """(line, module) for every import in `source` and every string that is a dotted module
    path of the project (`"experiments.cli"` handed to `python -m`)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
            out.append((node.lineno, node.module))
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            parts = node.value.split(".")
            if parts[0] in ("planners", "experiments") and all(p.isidentifier() for p in parts):
                out.append((node.lineno, node.value))
    return out


def layer_breaches(layer: str) -> list[str]:
    allowed = RULES[layer]
    bad = []
    for path in sorted((ROOT / "tests" / layer).rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        for line, module in used_modules(path.read_text(encoding="utf-8")):
            if not allowed(module):
                bad.append(f"{rel}:{line} uses {module}")
    return sorted(set(bad))


def test_collision_tests_use_only_collision_and_the_track_loader():
    bad = layer_breaches("collision")
    assert not bad, "move these tests to tests/experiments/:\n" + "\n".join(bad)


def test_planner_tests_use_neither_the_cli_nor_the_flight_nor_the_plots():
    bad = layer_breaches("planners")
    assert not bad, "move these tests to tests/experiments/:\n" + "\n".join(bad)


def test_the_rules_see_imports_inside_functions_and_module_strings():
    src = (
        "from experiments.tracks import load_track\n"
        "def t():\n"
        "    from experiments.flight.detect import gate_passes\n"
        "    import planners.legs\n"
        "    cmd = ['python', '-m', 'experiments.cli', 'plan']\n"
    )
    used = used_modules(src)
    assert [m for _, m in used if not _allowed_collision(m)] == [
        "experiments.flight.detect.gate_passes",
        "experiments.flight.detect",
        "planners.legs",
        "experiments.cli",
    ]
    assert {m for _, m in used if not _allowed_planners(m)} == {
        "experiments.flight.detect.gate_passes",
        "experiments.flight.detect",
        "experiments.cli",
    }
