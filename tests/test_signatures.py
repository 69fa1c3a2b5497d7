"""No function in the library or the applications takes more than 12 parameters.

A long parameter list is settings flattened back to scalars: pass the settings object (or a
small value object) instead. Counted from the source with `ast`: positional and keyword-only
parameters, not `*args` / `**kwargs`, not a method's `self` / `cls`; lambdas and nested
functions too.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("collision", "planners", "experiments")
MAX_PARAMETERS = 12

# As "path:function": functions allowed over the limit (none today; the racing line's compiled
# kernels take `NamedTuple`s of their parameters, as `planners.rrtstar_core.plan_leg` does).
ALLOWED: frozenset[str] = frozenset()


def parameter_count(node: ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda, method: bool) -> int:
    a = node.args
    names = [p.arg for p in (*a.posonlyargs, *a.args, *a.kwonlyargs)]
    static = not isinstance(node, ast.Lambda) and any(
        isinstance(d, ast.Name) and d.id == "staticmethod" for d in node.decorator_list
    )
    if method and not static and names and names[0] in ("self", "cls"):
        names = names[1:]
    return len(names)


def long_signatures(source: str, path: str) -> list[str]:
    """ "path:line name (n parameters)" for each function over MAX_PARAMETERS in `source`."""
    tree = ast.parse(source)
    methods = {
        id(f)
        for c in ast.walk(tree)
        if isinstance(c, ast.ClassDef)
        for f in c.body
        if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
    }
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            n = parameter_count(node, id(node) in methods)
            name = getattr(node, "name", "<lambda>")
            if n > MAX_PARAMETERS and f"{path}:{name}" not in ALLOWED:
                out.append(f"{path}:{node.lineno} {name} ({n} parameters)")
    return out


def test_no_function_takes_more_than_twelve_parameters():
    offenders = []
    for pkg in PACKAGES:
        for p in sorted((ROOT / pkg).rglob("*.py")):
            rel = p.relative_to(ROOT).as_posix()
            offenders += long_signatures(p.read_text(encoding="utf-8"), rel)
    assert not offenders, "over 12 parameters (pass a settings or value object):\n" + "\n".join(
        offenders
    )


def test_the_count_is_what_a_reader_counts():
    src = (
        "def f(a, b, c, d, e, f, g, h, i, j, k, l, m): pass\n"  # 13: over
        "def g(a, b, c, d, e, f, g, h, i, j, k, *args, l, **kw): pass\n"  # 12: at the limit
        "class C:\n"
        "    def m(self, a, b, c, d, e, f, g, h, i, j, k, l): pass\n"  # 12 without self
        "    @staticmethod\n"
        "    def s(self, a, b, c, d, e, f, g, h, i, j, k, l): pass\n"  # 13: self is a parameter
        "h = lambda a, b, c, d, e, f, g, h, i, j, k, l, m, /: 0\n"  # 13
    )
    assert sorted(long_signatures(src, "x.py")) == [
        "x.py:1 f (13 parameters)",
        "x.py:6 s (13 parameters)",
        "x.py:7 <lambda> (13 parameters)",
    ]
