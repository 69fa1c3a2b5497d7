"""Planner parameters declared with their types and ranges, checked before anything runs.

A planner declares each parameter as a `Param` (default, bounds, one line of help); the
registry turns the declarations into a strict pydantic model, so `goal_bias = 1.5`,
`range = 0` or `informed = "yes"` is a one-line error naming the parameter, and the type of a
parameter is its default's type (an integer default takes integers only, a float one any
number). A planner registered with plain defaults (a plugin's `{"crash_leg": 1}`) gets the
type checks without bounds.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import Field, create_model

from planners.settings import MAX_ITERATIONS, Settings

__all__ = ["Param", "declare", "params_model"]


@dataclass(frozen=True)
class Param:
    """One planner parameter: its default, its bounds, what it means."""

    default: Any
    help: str = ""
    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def field(self) -> tuple[type, Any]:
        kind = type(self.default) if self.default is not None else Any
        bounds = {
            k: getattr(self, k) for k in ("ge", "gt", "le", "lt") if getattr(self, k) is not None
        }
        return kind, Field(self.default, description=self.help or None, **bounds)


def declare(params: Mapping[str, Any]) -> dict[str, Param]:
    """Declarations from a mapping of `Param`s and/or plain defaults."""
    return {k: v if isinstance(v, Param) else Param(v) for k, v in params.items()}


def params_model(planner: str, params: Mapping[str, Param]) -> type[Settings]:
    """The strict model of one planner's parameters."""
    fields = {k: p.field() for k, p in params.items()}
    name = "Params_" + "".join(c if c.isalnum() else "_" for c in planner)
    return create_model(name, __base__=Settings, **fields)


# Shared declarations: one per meaning, used by every planner that has the parameter.
RANGE = Param(0.5, "metres: the longest edge a sample is steered to", gt=0, le=100)
GOAL_BIAS = Param(0.1, "probability a sample is the goal itself", ge=0, le=1)
REWIRE_FACTOR = Param(1.1, "k_rrg = rewire_factor * e * (1 + 1/d)", gt=0, le=100)
SIMPLIFY = Param(False, "shorten the returned path")


# biased-rrtstar's bounds; its defaults stay in planners.biased_rrtstar.DEFAULTS.
_OURS_BOUNDS: dict[str, dict[str, Any]] = {
    "range": {"gt": 0, "le": 100},
    "goal_bias": {"ge": 0, "le": 1},
    "rewire_factor": {"gt": 0, "le": 100},
    "converge_every": {"ge": 1, "le": MAX_ITERATIONS},
    "converge_patience": {"ge": 1, "le": MAX_ITERATIONS},
    "converge_tol": {"ge": 0, "lt": 1},
    "converge_cap": {"ge": 1, "le": MAX_ITERATIONS},
}


def ours_params() -> dict[str, Param]:
    """biased-rrtstar's declarations: its defaults with their bounds."""
    from planners.biased_rrtstar import DEFAULTS

    return {k: Param(v, **_OURS_BOUNDS.get(k, {})) for k, v in DEFAULTS.items()}
