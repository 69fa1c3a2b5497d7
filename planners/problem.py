"""Plain values between legs and planners: what a planner is handed and what it hands back."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from collision.track import DEFAULT_DIMS

if TYPE_CHECKING:  # the CLI reads this module's constants without loading the checker
    from collision.world import World

DEFAULT_ITERATIONS = 2000  # per leg, for a planner without a rule of its own for `Budget()`


@dataclass(frozen=True)
class Budget:
    """Per leg; whichever ends first. Iterations make a run reproducible, time makes it fair.

    Neither (`Budget()`) means the planner's own default: `biased-rrtstar` stops when it has
    converged (see its docstring), the OMPL planners run `DEFAULT_ITERATIONS`.
    """

    iterations: int | None = None
    time_limit: float | None = None  # seconds

    def __post_init__(self) -> None:
        if self.iterations is not None and self.iterations < 1:
            raise ValueError("iterations must be >= 1")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError("time_limit must be > 0")

    @property
    def unbudgeted(self) -> bool:
        return self.iterations is None and self.time_limit is None


@dataclass(frozen=True)
class Leg:
    """The geometry of one leg."""

    index: int
    from_label: str  # "takeoff", "gate 3", ...
    to_label: str  # "gate 1", "goal", ...
    start: np.ndarray  # (3,)
    goal: np.ndarray  # (3,)


@dataclass(frozen=True)
class LegProblem:
    """What a planner is handed."""

    leg: Leg
    world: World
    budget: Budget
    seed: int
    dims: int = DEFAULT_DIMS  # 2 = plan in x, y at fixed `altitude`
    altitude: float | None = None

    def lift(self, xy_or_xyz: np.ndarray) -> np.ndarray:
        """(N, dims) -> (N, 3): in 2D append the altitude."""
        a = np.asarray(xy_or_xyz, dtype=float)
        if self.dims == 3:
            return a
        z = np.full(a.shape[:-1] + (1,), float(self.altitude))
        return np.concatenate([a[..., :2], z], axis=-1)


@dataclass(frozen=True)
class LegResult:
    waypoints: np.ndarray  # (K, 3), start..goal, empty (0,3) if unsolved
    solved: bool
    length: float  # nan if unsolved
    time_s: float
    first_solution_s: float  # nan if never solved
    iterations: int
    collision_checks: int
    nodes: int
    progress: tuple[tuple[float, int, float], ...]  # (time_s, iterations, best_cost) samples
    tree: np.ndarray | None = None  # (E, 2, 3) edges, for plots
    failure: str = ""


def path_length(points: np.ndarray) -> float:
    """Sum of segment lengths of a (K, 3) polyline; nan for an empty one."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(p) == 0:
        return math.nan
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def unsolved(
    time_s: float,
    iterations: int,
    checks: int,
    nodes: int,
    failure: str,
    progress: tuple = (),
    tree: np.ndarray | None = None,
) -> LegResult:
    """The result of a leg no path was found for."""
    return LegResult(
        np.zeros((0, 3)),
        False,
        math.nan,
        time_s,
        math.nan,
        iterations,
        checks,
        nodes,
        tuple(progress),
        tree,
        failure,
    )
