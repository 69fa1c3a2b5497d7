"""One registry: planner name -> how to solve a leg, its default parameters, a one-line summary."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

from experiments.errors import UserError
from planners.problem import LegProblem, LegResult


@dataclass(frozen=True)
class PlannerSpec:
    name: str
    description: str
    defaults: Mapping[str, Any]
    solve: Callable[[LegProblem, Mapping[str, Any]], LegResult]
    available: bool = True
    reason: str = ""


class UnknownPlanner(UserError):
    """A planner name that is not registered (or not usable in this build)."""


_REGISTRY: dict[str, PlannerSpec] = {}


def register(spec: PlannerSpec) -> None:
    """Add (or replace) a planner; tests and benchmarks may register their own."""
    _REGISTRY[spec.name] = spec


def planner_names() -> list[str]:
    """Every registered name, ours first, then alphabetical."""
    _ensure_builtin()
    return sorted(_REGISTRY, key=lambda n: (n.startswith("ompl-"), n))


def all_planners() -> list[PlannerSpec]:
    """Every spec, available or not, in `planner_names` order."""
    return [_REGISTRY[n] for n in planner_names()]


def available_planner_names() -> list[str]:
    return [n for n in planner_names() if _REGISTRY[n].available]


def get_planner(name: str) -> PlannerSpec:
    """The spec of `name`; an unknown or unavailable name is a one-line UserError."""
    _ensure_builtin()
    spec = _REGISTRY.get(name)
    if spec is None:
        raise UnknownPlanner(
            f"unknown planner {name!r}; valid planners: {', '.join(available_planner_names())}"
        )
    if not spec.available:
        raise UnknownPlanner(f"planner {name!r} is unavailable: {spec.reason}")
    return spec


def resolve_params(spec: PlannerSpec, overrides: Mapping[str, Any] | None, where: str = "") -> dict:
    """Defaults with `overrides` applied; an unknown key or a wrong type is a one-line error."""
    params = dict(spec.defaults)
    prefix = f"{where}: " if where else ""
    for key, value in (overrides or {}).items():
        if key not in params:
            valid = ", ".join(sorted(params)) or "none"
            raise UserError(
                f"{prefix}unknown parameter {key!r} for planner {spec.name} (valid: {valid})"
            )
        default = params[key]
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int):
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif isinstance(default, float):
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            value = float(value) if ok else value
        else:
            ok = isinstance(value, type(default))
        if not ok:
            raise UserError(
                f"{prefix}parameter {key!r} of {spec.name} must be {type(default).__name__}, "
                f"not {value!r}"
            )
        params[key] = value
    return params


_loaded = False


def _ensure_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from planners.biased_rrtstar import DEFAULTS as OURS_DEFAULTS
    from planners.biased_rrtstar import DESCRIPTION as OURS_DESCRIPTION
    from planners.biased_rrtstar import solve as solve_ours
    from planners.ompl_planners import COMMON_DEFAULTS, OMPL_PLANNERS, solve_ompl

    register(PlannerSpec("biased-rrtstar", OURS_DESCRIPTION, OURS_DEFAULTS, solve_ours))
    for name, info in OMPL_PLANNERS.items():
        defaults = {**info.defaults, **COMMON_DEFAULTS}
        register(PlannerSpec(name, info.description, defaults, partial(solve_ompl, info),
                             available=not info.unavailable, reason=info.unavailable))
