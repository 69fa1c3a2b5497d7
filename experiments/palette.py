"""One colour per planner, from its name: the page, the report's plots and a run's plots agree.

The 14 shipped planners have fixed, well separated colours (Trubetskoy's 20 distinct colours,
the darker ones first); any other name (a plugin's) takes one of the six left by a stable hash,
so it too keeps its colour from run to run and machine to machine.
"""

from __future__ import annotations

import hashlib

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


def planner_color(name: str) -> str:
    """The planner's colour as ``#rrggbb``: fixed for shipped planners, hashed otherwise."""
    if name in _FIXED:
        return _FIXED[name]
    digest = hashlib.sha256(name.encode("utf-8", "surrogatepass")).digest()
    return _SPARE[int.from_bytes(digest[:4], "big") % len(_SPARE)]
