"""Every setting a user can give, defined once: types, defaults, bounds, one-line errors.

    PlanSettings         planner, params, seed, iterations, time_limit, approach, dims, simplify
    TrajectorySettings   method, v_max, a_max, max_spacing, scaling, gain (planners.motion.settings)
    FlightSettings       the trajectory's plus the simulation's (experiments.flight.settings)
    RaceSettings         plan + flight: what `experiments.race` runs
    RunConfig            a `--config` file of plan / fly / race: [planner], [plan], [flight]
    SweepSettings        a sweep's [bench] table; SweepConfig the whole sweep file

The command line, config files, the sweep worker, the speed scripts, the Python API and the
service all validate through these pydantic models (``Model.model_json_schema()`` gives the JSON
schema). A wrong value is ``file: key.path: message, got <value>`` (a `ConfigError`), found
before any work starts.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, field_validator, model_validator

from collision.track import DEFAULT_DIMS
from experiments.flight.settings import FlightSettings, Simulator
from planners.errors import ConfigError, InputError
from planners.motion.settings import TrajectoryMethod, TrajectorySettings
from planners.problem import Budget
from planners.settings import (
    SEED_LIMIT,
    Approach,
    Dims,
    Iterations,
    PlanOptions,
    PlanSettings,
    Seed,
    Settings,
    TimeLimit,
    error_lines,
    short,
    validate,
)

__all__ = [
    "SEED_LIMIT",
    "PlanOptions",
    "PlanSettings",
    "TrajectorySettings",
    "FlightSettings",
    "RaceSettings",
    "PlannerTable",
    "RunConfig",
    "SweepSettings",
    "SweepPlanner",
    "SweepConfig",
    "read_run_config",
    "validate",
    "error_lines",
    "DEFAULT_RUN_TIMEOUT",
    "MAX_RUN_TIMEOUT",
    "RunTimeout",
    "MAX_SEEDS",
    "MAX_TRIALS",
    "MinSuccess",
    "TrialSettings",
    "Uncertainty",
]


Uncertainty = Literal["inflate", "nominal", "replan"]
MAX_TRIALS = 100_000  # trials per seed: a count of true tracks drawn
MinSuccess = Annotated[
    float,
    Field(
        ge=0,
        le=1,
        description="exit 5 when a trial set's success rate is below this fraction (0..1)",
    ),
]


class TrialSettings(Settings):
    """How a Monte-Carlo trial set is judged (`gateplan race --trials N --min-success P`)."""

    min_success: MinSuccess | None = None


class RaceSettings(Settings):
    """One race: how to plan it, and how to turn it into motion and fly it.

    `uncertainty` is how the race meets a track's uncertain poses: "inflate" plans once on the
    world inflated by the margins (today's behaviour), "nominal" plans once on the nominal world
    (safety margin only) and flies blind, "replan" plans on the nominal world and replans the
    remaining legs whenever an object seen within the sensing range is not where it was
    thought. `trial` k flies the k-th true track drawn for the plan's seed (None: the nominal
    track is the truth).
    """

    plan: PlanSettings = PlanSettings()
    flight: FlightSettings = FlightSettings()
    uncertainty: Uncertainty = Field("inflate", description="inflate, nominal or replan")
    trial: int | None = Field(
        None, ge=0, lt=MAX_TRIALS, description="which true track of the seed is flown"
    )


class PlannerTable(Settings):
    """A config's [planner] table: a registered name and any of that planner's parameters."""

    model_config = ConfigDict(extra="allow")
    name: str | None = Field(None, min_length=1, max_length=200)

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class RunConfig(Settings):
    """A `--config` file of `gateplan plan`, `fly` and `race` (plan ignores [flight])."""

    planner: PlannerTable = PlannerTable()
    plan: PlanOptions = PlanOptions()
    flight: FlightSettings = FlightSettings()


def read_run_config(path: str) -> RunConfig:
    """Read and check a `--config` file: every key, and the planner's parameters."""
    from experiments.safe_parse import load_toml
    from planners.registry import get_planner, resolve_params

    data = load_toml(path, "config file", ConfigError)
    config = validate(RunConfig, data, path)
    table = config.planner
    if table.params and table.name is None:
        raise ConfigError(f"{path}: planner.name: missing (parameters need a planner name)")
    if table.name is not None:
        try:
            spec = get_planner(table.name)
        except InputError as e:
            raise ConfigError(f"{path}: planner.name: {e.lines[0]}") from None
        resolve_params(spec, table.params, path, "planner")
    return config


MAX_SEEDS = 100_000  # seeds per sweep: a count or a list
DEFAULT_RUN_TIMEOUT = 300.0
MAX_RUN_TIMEOUT = 7 * 86400.0  # seconds: a week (the process waits honour any value up to it)
RunTimeout = Annotated[
    float, Field(gt=0, le=MAX_RUN_TIMEOUT, description="seconds; a run still going is killed")
]


class SweepSettings(Settings):
    """A sweep's [bench] table."""

    name: str | None = Field(None, min_length=1, max_length=200)
    tracks: list[str] | str = Field(description="track paths or globs, relative to the config")
    seeds: list[Seed] | int = Field(description="a list of seeds, or a count n (seeds 0..n-1)")
    iterations: Iterations | None = None
    time_limit: TimeLimit | None = None
    fly: bool = False
    run_timeout: RunTimeout = DEFAULT_RUN_TIMEOUT
    approach: Approach = PlanOptions().approach
    simplify: bool = False
    dims: Dims = DEFAULT_DIMS
    plugins: list[str] = Field(
        default_factory=list,
        description=("installed module names, or .py files relative to the config: they run code"),
    )
    trials: int | None = Field(
        None,
        ge=1,
        le=MAX_TRIALS,
        description=(
            "true tracks drawn per seed (trials 0..N-1), each flown as a run; needs fly = true"
        ),
    )
    min_success: MinSuccess | None = None
    uncertainty: Uncertainty | list[Uncertainty] = Field(
        "inflate", description="policy, or a list of policies (a sweep axis)"
    )
    trajectory: TrajectoryMethod | list[TrajectoryMethod] | None = Field(
        None,
        description=(
            "trajectory method, or a list of methods (a sweep axis); default: [flight] method"
        ),
    )

    sim: Simulator | list[Simulator] | None = Field(
        None,
        description="simulator, or a list of simulators (a sweep axis); default: [flight] sim",
    )

    @field_validator("uncertainty", "trajectory", "sim")
    @classmethod
    def _policies(cls, v):
        if isinstance(v, list) and (not v or len(set(v)) != len(v)):
            raise ValueError(f"expected a non-empty list of distinct names, got {short(v)}")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: list[int] | int) -> list[int] | int:
        if isinstance(v, int):
            if not 1 <= v <= MAX_SEEDS:
                raise ValueError(f"a count must be within 1..{MAX_SEEDS}, got {v}")
        elif not 1 <= len(v) <= MAX_SEEDS:
            raise ValueError(f"expected 1..{MAX_SEEDS} seeds, got {len(v)}")
        elif len(set(v)) != len(v):
            raise ValueError(f"seeds repeat, got {short(v)}")
        return v

    @field_validator("tracks")
    @classmethod
    def _tracks(cls, v: list[str] | str) -> list[str] | str:
        if not v or (isinstance(v, list) and not all(v)):
            raise ValueError("expected a non-empty list of track paths or globs")
        return v

    @model_validator(mode="after")
    def _check(self) -> SweepSettings:
        if Budget(self.iterations, self.time_limit).unbudgeted:
            raise ValueError("a budget is required: iterations and/or time_limit per leg")
        if self.trials is not None and not self.fly:
            raise ValueError("trials are flights: set fly = true")
        if self.trajectory is not None and not self.fly:
            raise ValueError("trajectory methods are compared by flying: set fly = true")
        if self.sim is not None and not self.fly:
            raise ValueError("simulators are compared by flying: set fly = true")
        return self

    @property
    def policies(self) -> tuple[str, ...]:
        return (
            tuple(self.uncertainty) if isinstance(self.uncertainty, list) else (self.uncertainty,)
        )

    @property
    def methods(self) -> tuple[str | None, ...]:
        """The trajectory methods swept (None: the [flight] method, no axis)."""
        if self.trajectory is None:
            return (None,)
        return tuple(self.trajectory) if isinstance(self.trajectory, list) else (self.trajectory,)

    @property
    def sims(self) -> tuple[str | None, ...]:
        """The simulators swept (None: the [flight] sim, no axis)."""
        if self.sim is None:
            return (None,)
        return tuple(self.sim) if isinstance(self.sim, list) else (self.sim,)

    @property
    def seed_list(self) -> tuple[int, ...]:
        return tuple(range(self.seeds)) if isinstance(self.seeds, int) else tuple(self.seeds)


class SweepPlanner(Settings):
    """One [[planners]] table: a planner name, an optional label, that planner's parameters."""

    model_config = ConfigDict(extra="allow")
    name: str = Field(min_length=1, max_length=200)
    label: str | None = Field(
        None,
        min_length=1,
        max_length=200,
        pattern=r"^[^\n/\\]*[^\s/\\][^\n/\\]*$",
        description="unique; text without newlines or slashes",
    )

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class SweepConfig(Settings):
    """A whole sweep file: [bench], [[planners]], [flight]."""

    bench: SweepSettings
    planners: list[SweepPlanner] = Field(min_length=1, max_length=1000)
    flight: FlightSettings = FlightSettings()

    @model_validator(mode="after")
    def _check(self) -> SweepConfig:
        labels = [p.label or p.name for p in self.planners]
        for i, label in enumerate(labels):
            if label in labels[:i]:
                raise ValueError(
                    f"planners[{i}].label: label {label!r} is used twice; give each config a label"
                )
        if self.flight.gui or self.flight.video:
            raise ValueError("flight: gui and video are not sweep settings")
        return self
