"""Typed field readers shared by the track formats: each reports into `Problems`, never raises."""

from __future__ import annotations

import math
from typing import Any

from experiments.safe_parse import shown
from experiments.tracks.errors import Problems

MISSING = object()
# Every number in a track is metres or radians; a track is at most 2 * LIMIT across. Larger values
# are typos, and would make the collision world's broad-phase grids needlessly large.
LIMIT = 100.0
MAX_NAME = 100  # characters of a track's name: it names run folders and report sections


def in_range(v: float) -> bool:
    return math.isfinite(v) and abs(v) <= LIMIT


def _lookup(p: Problems, table: dict, key: str, where: str, default: Any) -> tuple[str, Any, bool]:
    """The key's full name, its value and whether the table gives it; an absent key has the
    `default`, or is reported missing when there is none (`MISSING`: the key is required)."""
    name = f"{where}.{key}" if where else key
    if key in table:
        return name, table[key], True
    if default is MISSING:
        p.add(name, "missing required key")
    return name, default, False


def check_keys(p: Problems, table: Any, where: str, allowed: set[str]) -> dict:
    if not isinstance(table, dict):
        p.add(where, f"expected a table, got {type(table).__name__}")
        return {}
    for key in table:
        if key not in allowed:
            p.add(f"{where}.{key}" if where else key, "unknown key")
    return table


def number(
    p: Problems,
    table: dict,
    key: str,
    where: str,
    default: Any = MISSING,
    positive: bool = False,
    nonneg: bool = False,
) -> float | None:
    name, v, given = _lookup(p, table, key, where, default)
    if not given:
        return None if v is MISSING else v
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        p.add(name, f"expected a number, got {shown(v)}")
        return None
    v = float(v)
    if not math.isfinite(v):
        p.add(name, f"expected a finite number, got {v}")
        return None
    if abs(v) > LIMIT:
        p.add(name, f"expected a number within +-{LIMIT:g} (metres or radians), got {v:g}")
        return None
    if positive and v <= 0:
        p.add(name, f"must be > 0, got {v}")
        return None
    if nonneg and v < 0:
        p.add(name, f"must be >= 0, got {v}")
        return None
    return v


def vector(
    p: Problems, table: dict, key: str, where: str, sizes: tuple[int, ...], default: Any = MISSING
) -> tuple[float, ...] | None:
    name, v, given = _lookup(p, table, key, where, default)
    if not given:
        return None if v is MISSING else v
    if not isinstance(v, list) or len(v) not in sizes:
        want = " or ".join(str(s) for s in sizes)
        p.add(name, f"expected a list of {want} numbers, got {shown(v)}")
        return None
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            p.add(f"{name}[{i}]", f"expected a finite number, got {shown(x)}")
            return None
        if abs(x) > LIMIT:
            p.add(f"{name}[{i}]", f"expected a number within +-{LIMIT:g} (metres), got {x:g}")
            return None
        out.append(float(x))
    return tuple(out)


def string(
    p: Problems,
    table: dict,
    key: str,
    where: str,
    default: Any = MISSING,
    max_len: int | None = None,
) -> str | None:
    name, v, given = _lookup(p, table, key, where, default)
    if not given:
        return None if v is MISSING else v
    if not isinstance(v, str):
        p.add(name, f"expected a string, got {shown(v)}")
        return None
    if max_len is not None and len(v) > max_len:
        p.add(name, f"at most {max_len} characters, got {len(v)}")
        return None
    return v


def boolean(p: Problems, table: dict, key: str, where: str, default: bool) -> bool:
    name = f"{where}.{key}" if where else key
    v = table.get(key, default)
    if not isinstance(v, bool):
        p.add(name, f"expected true or false, got {shown(v)}")
        return default
    return v


def integer(p: Problems, table: dict, key: str, where: str) -> int | None:
    name, v, given = _lookup(p, table, key, where, MISSING)
    if not given:
        return None
    if isinstance(v, bool) or not isinstance(v, int):
        p.add(name, f"expected an integer, got {shown(v)}")
        return None
    return v
