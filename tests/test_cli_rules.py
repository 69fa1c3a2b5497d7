"""House rules for every command line: no argparse prefix matching (a `--sim crazyflow` must not
be read as `--simplify`), checked over the source so a new parser cannot forget it."""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _parser_calls():
    for path in sorted((ROOT / "experiments").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in ("ArgumentParser", "add_parser"):
                yield path.relative_to(ROOT), node


def test_every_parser_refuses_abbreviations():
    missing = [
        f"{path}:{node.lineno}"
        for path, node in _parser_calls()
        if not any(
            k.arg == "allow_abbrev" and isinstance(k.value, ast.Constant) and k.value.value is False
            for k in node.keywords
        )
    ]
    assert not missing, f"argparse parsers without allow_abbrev=False: {missing}"


@pytest.mark.integration
@pytest.mark.parametrize("argv", [["plan", "--simp"], ["race", "--iter", "5"]])
def test_an_abbreviated_flag_is_refused(argv):
    r = subprocess.run(
        [sys.executable, "-m", "experiments.cli", *argv],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    assert r.returncode == 2
    assert "unrecognized arguments" in r.stderr
