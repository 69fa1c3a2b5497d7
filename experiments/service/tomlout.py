"""Write the small TOML documents the service hands to `gateplan bench` (no writer ships with
Python; a sweep config holds only tables, arrays of tables and scalar or list values)."""

from __future__ import annotations

import json
import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # JSON's escapes are a subset of TOML basic strings'
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} as TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _table(lines: list[str], name: str, table: dict) -> None:
    table = {k: v for k, v in table.items() if v is not None}  # TOML has no null: unset
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict) and not _is_table_array(v)}
    if name:
        lines.append(f"[{name}]")
    lines += [f"{json.dumps(k)} = {_value(v)}" for k, v in scalars.items()]
    for k, v in table.items():
        key = f"{name}.{json.dumps(k)}" if name else json.dumps(k)
        if isinstance(v, dict):
            _table(lines, key, v)
        elif _is_table_array(v):
            for item in v:
                lines.append(f"[[{key}]]")
                lines += [
                    f"{json.dumps(a)} = {_value(b)}" for a, b in item.items() if b is not None
                ]


def dumps(data: dict) -> str:
    lines: list[str] = []
    _table(lines, "", data)
    return "\n".join(lines) + "\n"
