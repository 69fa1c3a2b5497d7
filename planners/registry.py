"""One registry: planner name -> how to solve a leg, its declared parameters, a one-line summary.

Each planner declares its parameters (`planners.params.Param`: default, type, range); the
registry checks overrides against them before anything runs. Plugins add planners with
`register(PlannerSpec(name, description, params, solve))`, where `params` may be plain
defaults.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

from planners.errors import ConfigError, UnknownPlanner
from planners.params import declare, params_model
from planners.problem import LegProblem, LegResult
from planners.settings import Settings, validate

__all__ = [
    "PlannerSpec",
    "UnknownPlanner",
    "register",
    "planner_names",
    "all_planners",
    "available_planner_names",
    "get_planner",
    "resolve_params",
]


@dataclass(frozen=True)
class PlannerSpec:
    """A planner: `params` maps each parameter name to its `Param` (or a plain default)."""

    name: str
    description: str
    params: Mapping[str, Any]
    solve: Callable[[LegProblem, Mapping[str, Any]], LegResult]
    available: bool = True
    reason: str = ""
    time_dependent: str = ""  # why equal seeds and budgets may give different results, if so

    def __post_init__(self) -> None:
        object.__setattr__(self, "params", declare(self.params))

    @functools.cached_property
    def model(self) -> type[Settings]:
        """The strict model of the parameters, built when first needed (a command that plans
        with one planner builds one, not one per registered planner)."""
        return params_model(self.name, self.params)

    @property
    def defaults(self) -> dict[str, Any]:
        return {k: p.default for k, p in self.params.items()}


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
    """The spec of `name`; an unknown or unavailable name is a one-line UnknownPlanner."""
    _ensure_builtin()
    spec = _REGISTRY.get(name)
    if spec is None:
        raise UnknownPlanner(
            f"unknown planner {name!r}; valid planners: {', '.join(available_planner_names())}"
        )
    if not spec.available:
        raise UnknownPlanner(f"planner {name!r} is unavailable: {spec.reason}")
    return spec


def resolve_params(
    spec: PlannerSpec, overrides: Mapping[str, Any] | None, source: str = "", key: str = ""
) -> dict:
    """Defaults with `overrides` applied, checked against the planner's declarations.

    Problems are one line each: `source: key.param: message` (`source` defaults to the
    planner's name).
    """
    overrides = dict(overrides or {})
    source = source or f"planner {spec.name}"
    prefix = f"{key}." if key else ""
    unknown = [k for k in overrides if k not in spec.params]
    if unknown:
        known = ", ".join(sorted(spec.params)) or "none"
        raise ConfigError(
            [
                f"{source}: {prefix}{k}: unknown parameter of {spec.name!r} (known: {known})"
                for k in unknown
            ]
        )
    return validate(spec.model, overrides, source, prefix).model_dump()


_loaded = False


def _ensure_builtin() -> None:
    global _loaded
    if _loaded:
        return
    _loaded = True
    from planners.biased_rrtstar import DESCRIPTION as OURS_DESCRIPTION
    from planners.biased_rrtstar import solve as solve_ours
    from planners.ompl_planners import COMMON_PARAMS, OMPL_PLANNERS, solve_ompl
    from planners.params import ours_params

    register(PlannerSpec("biased-rrtstar", OURS_DESCRIPTION, ours_params(), solve_ours))
    for name, info in OMPL_PLANNERS.items():
        params = {**info.params, **COMMON_PARAMS}
        register(
            PlannerSpec(
                name,
                info.description,
                params,
                partial(solve_ompl, info),
                available=not info.unavailable,
                reason=info.unavailable,
                time_dependent=info.time_dependent,
            )
        )
