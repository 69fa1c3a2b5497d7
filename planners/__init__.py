"""Planning and what turns a plan into motion (imports `collision`, never `experiments`).

Race planning
    plan_race(track, planner, seed=, iterations=, time_limit=, world=) -> RacePlan
    RacePlan            the planned race: legs, results, joined path; ``to_dict()``
    Budget              iterations and/or seconds per leg (neither: the planner's own rule)
Trajectories (``planners.motion``)
    build_trajectory(plan, world, TrajectorySettings(v_max=, a_max=, ...)) -> Trajectory
    Trajectory          the verified, time-parameterised path; ``states(t)``, ``to_dict()``
Settings (pydantic models: defaults, bounds, JSON schema)
    PlanSettings, PlanOptions, TrajectorySettings
Planners
    planner_names(), get_planner(name), register(PlannerSpec(...)), PlannerSpec, Param
Errors (``planners.errors``)
    GateplanError and its kinds: InputError, TrackError, ConfigError, UnknownPlanner,
    OutputError, PlanningError, FlightError, Interrupted

Names are loaded on first use, so ``import planners`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from collision.lazy import lazy_attributes
from planners.errors import *  # noqa: F403 (the library's error types, all re-exported)
from planners.errors import __all__ as _ERRORS

if TYPE_CHECKING:  # what IDEs and type checkers see; loaded lazily at run time
    from planners.motion.curve import Trajectory
    from planners.motion.settings import TrajectorySettings
    from planners.motion.trajectory import TrajectoryError, build_trajectory
    from planners.params import Param
    from planners.problem import Budget
    from planners.race import RacePlan, plan_race
    from planners.registry import PlannerSpec, get_planner, planner_names, register
    from planners.settings import PlanOptions, PlanSettings

_LAZY = {
    "plan_race": "planners.race",
    "RacePlan": "planners.race",
    "Budget": "planners.problem",
    "build_trajectory": "planners.motion.trajectory",
    "Trajectory": "planners.motion.curve",
    "TrajectoryError": "planners.motion.trajectory",
    "PlanSettings": "planners.settings",
    "PlanOptions": "planners.settings",
    "TrajectorySettings": "planners.motion.settings",
    "planner_names": "planners.registry",
    "get_planner": "planners.registry",
    "register": "planners.registry",
    "PlannerSpec": "planners.registry",
    "Param": "planners.params",
}

__all__ = [*_ERRORS, *_LAZY]


__getattr__, __dir__ = lazy_attributes(__name__, _LAZY, _ERRORS)
