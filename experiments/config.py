"""Planner config files: a TOML `[planner]` table naming the planner and overriding parameters.

```toml
[planner]
name = "ompl-rrtstar"      # any name `gateplan planners` lists
range = 0.4                # any of that planner's parameters
goal_bias = 0.2

[plan]                     # optional: defaults for `gateplan plan` (flags override them)
seed = 3
iterations = 3000
time_limit = 1.0
approach = 0.3
dims = 3
simplify = false
```
A bad file is one line naming the file and the key (exit 2), never a traceback.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from typing import Any

from experiments.errors import UserError

_PLAN_KEYS: dict[str, tuple[type, ...]] = {
    "seed": (int,),
    "iterations": (int,),
    "time_limit": (int, float),
    "approach": (int, float),
    "dims": (int,),
    "simplify": (bool,),
}


@dataclass(frozen=True)
class PlannerConfig:
    name: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    plan: dict[str, Any] = field(default_factory=dict)
    path: str = ""


def read_config(path: str) -> PlannerConfig:
    """Read and check a config file against the planner registry."""
    from planners.registry import get_planner, resolve_params

    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except OSError as e:
        raise UserError(f"{path}: cannot read file: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{path}: TOML syntax error: {e}") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file (cannot decode as UTF-8)") from None
    for key in data:
        if key not in ("planner", "plan"):
            raise UserError(f"{path}: {key}: unknown key (expected tables [planner] and [plan])")
    table = data.get("planner", {})
    if not isinstance(table, dict):
        raise UserError(f"{path}: planner: must be a table")
    name = table.get("name")
    if name is not None and not isinstance(name, str):
        raise UserError(f"{path}: planner.name: must be a string")
    overrides = {k: v for k, v in table.items() if k != "name"}
    if overrides and name is None:
        raise UserError(f"{path}: planner.name: missing (parameters need a planner name)")
    if name is not None:
        try:
            spec = get_planner(name)
        except UserError as e:
            raise UserError(f"{path}: planner.name: {e.lines[0]}") from None
        try:
            resolve_params(spec, overrides)
        except UserError as e:
            raise UserError(f"{path}: planner: {e.lines[0]}") from None
    plan = data.get("plan", {})
    if not isinstance(plan, dict):
        raise UserError(f"{path}: plan: must be a table")
    for key, value in plan.items():
        types = _PLAN_KEYS.get(key)
        if types is None:
            raise UserError(f"{path}: plan.{key}: unknown key (valid: {', '.join(_PLAN_KEYS)})")
        if isinstance(value, bool) and bool not in types or not isinstance(value, types):
            raise UserError(f"{path}: plan.{key}: must be {types[-1].__name__}, not {value!r}")
    return PlannerConfig(name, overrides, dict(plan), path)
