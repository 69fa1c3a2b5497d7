"""The docs as a user reads them: the README stays a front door (at most 200 lines), every
relative link in it and in the reference pages beside the code leads to a file, every example
`gateplan ...` command in them is one the real parser accepts (its command and every flag), and
every speed script they name exists. Synopsis lines (`[--flag X]`) are the parsers' own help and
are not checked here."""

from __future__ import annotations

import importlib.util
import re
import shlex
from pathlib import Path

import pytest

from experiments.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md"] + sorted(
    p.relative_to(ROOT).as_posix()
    for package in ("collision", "planners", "experiments")
    for p in (ROOT / package).rglob("*.md")
)


def _blocks(text: str) -> list[str]:
    """Lines of the page's code: fenced blocks and 4-space indented blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if fenced or line.startswith("    "):
            lines.append(line.strip())
    return lines


def _commands(text: str, head: str) -> list[str]:
    out, joined = [], ""
    for line in _blocks(text):
        joined = f"{joined} {line[:-1]}" if joined else line
        if line.endswith("\\"):
            continue
        cmd, joined = joined, ""
        for piece in re.split(r"\s(?:&&|;)\s", cmd):
            piece = re.sub(r"(^|\s)#.*$", "", piece).strip()  # a comment after the command
            piece = re.sub(r"^cd \S+\s*&&\s*", "", piece)
            if piece.startswith(head) and "[" not in piece and "|" not in piece:
                out.append(piece)
    return out


def test_readme_is_a_front_door():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 200
    for page in (
        "experiments/tracks/TRACK_FORMAT.md",
        "experiments/service/README.md",
        "experiments/bench/README.md",
        "planners/README.md",
    ):
        assert f"]({page})" in (ROOT / "README.md").read_text(encoding="utf-8"), page


@pytest.mark.parametrize("page", PAGES)
def test_relative_links_lead_to_files(page):
    path = ROOT / page
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text(encoding="utf-8")):
        if re.match(r"[a-z]+:", target):
            continue
        assert (path.parent / target).exists(), f"{page}: link to {target} leads nowhere"


@pytest.mark.parametrize("page", PAGES)
def test_example_commands_parse(page):
    for cmd in _commands((ROOT / page).read_text(encoding="utf-8"), "gateplan "):
        argv = shlex.split(cmd)[1:]
        parser, _ = build_parser(argv[0] if argv else None)
        try:
            parser.parse_args(argv)
        except SystemExit as e:
            if e.code:  # --help and --version exit 0
                pytest.fail(f"{page}: `{cmd}` is refused by gateplan's parser")


@pytest.mark.parametrize("page", PAGES)
def test_named_speed_scripts_exist(page):
    text = (ROOT / page).read_text(encoding="utf-8")
    for module in set(re.findall(r"python -m (experiments\.[a-z_.]+[a-z_])", text)):
        assert importlib.util.find_spec(module) is not None, f"{page}: no module {module}"
