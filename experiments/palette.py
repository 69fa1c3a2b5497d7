"""One colour per planner, from its name: the page, the report's plots and a run's plots agree.

The 14 shipped planners have fixed, well separated colours (Trubetskoy's 20 distinct colours,
the darker ones first); any other name (a plugin's) takes one of the six left by a stable hash,
so it too keeps its colour from run to run and machine to machine. Two such names that hash to
the same colour are told apart among the names in play (`planner_colors`: the registered
planners and the one asked for): in sorted order each takes its hashed colour or the next free
one, so up to six other planners beside the shipped ones all get colours of their own, the same
on every machine with the same plugins. Beyond six, colours repeat.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable

# Sasha Trubetskoy's "20 simple, distinct colours", reordered so the shipped planners get the
# ones that read best on white.
PALETTE: tuple[str, ...] = (
    "#4363d8",  # blue
    "#e6194b",  # red
    "#3cb44b",  # green
    "#f58231",  # orange
    "#911eb4",  # purple
    "#42d4f4",  # cyan
    "#f032e6",  # magenta
    "#469990",  # teal
    "#9a6324",  # brown
    "#800000",  # maroon
    "#808000",  # olive
    "#000075",  # navy
    "#a9a9a9",  # grey
    "#bfef45",  # lime
    "#ffe119",  # yellow
    "#dcbeff",  # lavender
    "#fabed4",  # pink
    "#ffd8b1",  # apricot
    "#aaffc3",  # mint
    "#fffac8",  # beige
)

SHIPPED_ORDER: tuple[str, ...] = (
    "biased-rrtstar",
    "ompl-rrtconnect",
    "ompl-rrtstar",
    "ompl-informedrrtstar",
    "ompl-bitstar",
    "ompl-rrt",
    "ompl-sorrtstar",
    "ompl-fmt",
    "ompl-bfmt",
    "ompl-prm",
    "ompl-prmstar",
    "ompl-kpiece1",
    "ompl-bkpiece1",
    "ompl-lbkpiece1",
)

_FIXED = dict(zip(SHIPPED_ORDER, PALETTE, strict=False))
_SPARE = PALETTE[len(SHIPPED_ORDER) :]


def _hashed(name: str) -> int:
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).digest()
    return int.from_bytes(digest[:4], "big") % len(_SPARE)


def planner_colors(names: Iterable[str]) -> dict[str, str]:
    """Colours for `names` together: shipped ones fixed, the others distinct among themselves
    (hashed colour, else the next free spare one, in sorted order) while six suffice."""
    names = list(dict.fromkeys(names))
    out = {n: _FIXED[n] for n in names if n in _FIXED}
    others = sorted(n for n in names if n not in _FIXED)
    taken: set[str] = set()
    for n in others:
        i = _hashed(n)
        if len(taken) < len(_SPARE):
            while _SPARE[i] in taken:
                i = (i + 1) % len(_SPARE)
        taken.add(_SPARE[i])
        out[n] = _SPARE[i]
    return {n: out[n] for n in names}


def planner_color(name: str) -> str:
    """The planner's colour as ``#rrggbb``: fixed for shipped planners; otherwise hashed, told
    apart from the other registered planners (see the module docstring)."""
    if name in _FIXED:
        return _FIXED[name]
    from planners.registry import planner_names

    return planner_colors([*planner_names(), name])[name]
