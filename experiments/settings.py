"""Every setting a user can give, defined once: types, defaults, bounds, one-line errors.

    PlanSettings         planner, params, seed, iterations, time_limit, approach, dims, simplify
    TrajectorySettings   method, v_max, a_max, max_spacing, scaling, gain
    FlightSettings       the trajectory's fields plus the simulation's (rates, phases, video)
    RaceSettings         plan + flight: what `experiments.race` runs
    RunConfig            a `--config` file of plan / fly / race: [planner], [plan], [flight]
    SweepSettings        a sweep's [bench] table; SweepConfig the whole sweep file

The command line, config files, the sweep worker, the speed scripts, the Python API and the
service all validate through these pydantic models (``Model.model_json_schema()`` gives the JSON
schema). A wrong value is ``file: key.path: message, got <value>`` (a `ConfigError`), found
before any work starts.
"""

from __future__ import annotations

import os
import sys
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, ValidationInfo, field_validator, model_validator

from collision.track import DEFAULT_DIMS
from planners.errors import ConfigError, InputError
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
    TrajectoryMethod,
    TrajectorySettings,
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
    "Simulator",
]


Simulator = Literal["pybullet", "crazyflow"]
CRAZYFLOW_HINT = "pip install 'gateplan[crazyflow]'"


def crazyflow_available() -> bool:
    """Is crazyflow installed? (Found, not imported: importing it sets SCIPY_ARRAY_API, which
    must never happen in the user's process; it flies in a child process.)"""
    import importlib.util

    return importlib.util.find_spec("crazyflow") is not None


# crazyflow flies lsy_drone_racing's conditions: its rates unless the user gives others
PEER_RATES = {"ctrl_freq": 50, "pyb_freq": 500}


class FlightSettings(TrajectorySettings):
    """The trajectory limits plus the flight's settings (the `[flight]` table).

    `sim` is the simulator that flies: "pybullet" (ours: 240 Hz physics, 48 Hz setpoints) or
    "crazyflow" (lsy_drone_racing's, an optional extra: 500 Hz physics and 50 Hz state
    commands by default, `experiments.flight.crazyflow_flight`).
    """

    sim: Simulator = Field(
        "pybullet",
        description="simulator: pybullet, or crazyflow (pip install 'gateplan[crazyflow]')",
    )
    ctrl_freq: int = Field(48, ge=10, le=2000, description="control (setpoint) rate, Hz")
    pyb_freq: int = Field(240, ge=240, le=2000, description="physics rate, Hz")
    takeoff_duration: float = Field(2.0, ge=0.1, le=60, description="s")
    hover_s: float = Field(
        0.0,
        ge=0,
        le=60,
        description="s of hover at the takeoff point before the track (--hover; a separate "
        "takeoff then comes first)",
    )
    from_ground: bool = Field(
        True,
        description="the race on lsy's clock: the trajectory starts at rest on the ground (the "
        "takeoff part of it) and runs on past the last gate before it stops; false (with "
        "--hover S): a separate takeoff and hover first, a stop at the last gate's exit point",
    )
    hold_s: float = Field(0.5, ge=0, le=60, description="s")
    land_height: float = Field(0.03, ge=0, le=1, description="m")
    land_duration: float = Field(2.0, ge=0.1, le=60, description="s")
    off_s: float = Field(0.5, ge=0, le=60, description="s")
    acc_preview: float = Field(
        0.08, ge=0, le=1, description="s: acceleration feed-forward taken this far ahead"
    )
    drag: bool = True
    ground_effect: bool = True
    gui: bool = False
    video: str | None = Field(None, max_length=4096, description=".gif or .mp4 to save")
    video_fps: int = Field(15, ge=1, le=120)
    video_width: int = Field(480, ge=16, le=4096)
    video_height: int = Field(360, ge=16, le=4096)
    video_camera: Literal["chase", "overview"] = "chase"
    latency: str | float = Field(
        "measured",
        description=(
            "how long a replan takes in the flight: measured (its real wall time) or SECONDS "
            "(every replan takes exactly that long in simulated time: the same flight on any "
            "machine)"
        ),
    )

    @field_validator("latency", mode="before")
    @classmethod
    def _latency(cls, v):
        if v == "measured":
            return v
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v <= 10:
            raise ValueError("expected 'measured' or seconds within (0, 10]")
        return float(v)

    @model_validator(mode="before")
    @classmethod
    def _peer_rates(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("sim") == "crazyflow":
            # from the ground, crazyflow's state controller lags the climb by 0.2-0.3 m and
            # loses the default track after gate 1 (measured): its separate takeoff stays
            return {**PEER_RATES, "from_ground": False, **data}
        return data

    @model_validator(mode="before")
    @classmethod
    def _hover_in_air(cls, data: Any) -> Any:
        """A hover (`--hover S`) is at the takeoff point: the trajectory starts there."""
        if isinstance(data, dict) and "from_ground" not in data:
            hover = data.get("hover_s", 0)
            if isinstance(hover, (int, float)) and not isinstance(hover, bool) and hover > 0:
                return {**data, "from_ground": False}
        return data

    @model_validator(mode="after")
    def _rates(self) -> FlightSettings:
        if self.hover_s > 0 and self.from_ground:
            raise ValueError(
                "hover_s: a hover is at the takeoff point in the air; it needs from_ground = false"
            )
        if self.ctrl_freq > self.pyb_freq:
            raise ValueError(
                f"ctrl_freq ({self.ctrl_freq}) must not exceed pyb_freq ({self.pyb_freq})"
            )
        if self.pyb_freq % self.ctrl_freq:
            raise ValueError(
                f"pyb_freq ({self.pyb_freq}) must be a multiple of ctrl_freq ({self.ctrl_freq})"
            )
        return self

    def check(self) -> None:
        """What depends on this machine, not on the values: a display, the video's folder,
        the crazyflow extra."""
        if self.sim == "crazyflow":
            if not crazyflow_available():
                raise InputError(f"--sim crazyflow: crazyflow is not installed; {CRAZYFLOW_HINT}")
            if self.gui or self.video:
                raise InputError("--sim crazyflow: --gui and --video are PyBullet's only")
        if self.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
            # PyBullet's GUI exits the whole process when there is no X server
            raise InputError(
                "--gui: no display (DISPLAY is not set); fly headless and use --video FILE instead"
            )
        if self.video:
            from experiments.flight.video import check_video_path

            check_video_path(self.video)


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

    @field_validator("uncertainty")
    @classmethod
    def _sim_policy(cls, v: str, info: ValidationInfo) -> str:
        flight = info.data.get("flight")
        if v == "replan" and flight is not None and flight.sim == "crazyflow":
            raise ValueError("'replan' flies in pybullet only (crazyflow: inflate or nominal)")
        return v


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
