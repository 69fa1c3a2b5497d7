"""A sweep's records: one run row, its leg rows and progress samples, as typed values.

Each table's columns are its record type's fields, in order, and a run row's defaults are the
values of a run that did not finish (so a failure record is the spec's fields and a reason).
Records travel as plain dicts (`asdict`), written to JSON by the run's process.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

Int64 = int  # a count or id, stored as a nullable int64 column (exact text beyond 64 bits)
NAN = math.nan


@dataclass(frozen=True)
class RunRow:
    """One run of the sweep: what was asked (from the spec), then what came out."""

    run_id: str
    index: Int64
    track: str
    track_path: str
    label: str
    planner: str
    params: str  # JSON, sorted keys
    seed: Int64
    iterations_budget: Int64 | None
    time_limit_budget: float | None
    fly: bool
    status: str = "failed"
    solved: bool = False
    legs: Int64 = 0
    legs_solved: Int64 = 0
    length: float = NAN
    planning_time_s: float = NAN
    first_solution_s: float = NAN
    warmup_s: float = NAN
    iterations: Int64 = 0
    collision_checks: Int64 = 0
    nodes: Int64 = 0
    flown: bool = False
    flight_success: bool | None = None
    lap_time_s: float = NAN
    flight_time_s: float = NAN
    planned_duration_s: float = NAN
    max_tracking_error_m: float = NAN
    mean_tracking_error_m: float = NAN
    min_clearance_m: float = NAN
    gates_passed: str = "[]"  # JSON
    collisions: Int64 = 0
    failure: str = ""
    worker_time_s: float = NAN
    cpu_s: float = NAN
    elapsed_s: float = NAN
    max_rss_mb: float = NAN
    waypoints: str = "[]"  # JSON
    trial: int | None = None
    uncertainty: str = "inflate"
    success: bool = False
    replans: int = 0
    max_replan_latency_s: float = NAN
    flown_path: str | None = None  # JSON x, y of the flown track phase (flights only)
    trajectory: str = "spline"
    trajectory_made: str = ""
    trajectory_fallback: str = ""
    point_mass_lap_s: float = NAN
    lap_ratio: float = NAN
    trajectory_solve_cpu_s: float = NAN
    sim: str = "pybullet"
    race_time_s: float = NAN


@dataclass(frozen=True)
class LegRow:
    """One gate leg of a run."""

    run_id: str
    track: str
    label: str
    planner: str
    seed: Int64
    leg: Int64
    from_: str  # the column is "from" (a keyword here)
    to: str
    solved: bool
    length: float
    time_s: float
    first_solution_s: float
    iterations: Int64
    collision_checks: Int64
    nodes: Int64
    failure: str
    waypoints: str  # JSON
    trivial: bool


@dataclass(frozen=True)
class ProgressRow:
    """One best-cost sample of a leg's search."""

    run_id: str
    track: str
    label: str
    seed: Int64
    leg: Int64
    time_s: float
    iterations: Int64
    best_cost: float


def column(name: str) -> str:
    return name.rstrip("_")


def columns(record: type) -> list[str]:
    return [column(f.name) for f in fields(record)]


def as_row(record) -> dict:
    """The record as its table's row (column name -> value), in column order."""
    return {column(f.name): getattr(record, f.name) for f in fields(record)}


RUN_COLUMNS = columns(RunRow)
LEG_COLUMNS = columns(LegRow)
PROGRESS_COLUMNS = columns(ProgressRow)
# Integer columns of any table: int64 in the tables (see `storage.int_column`).
INT_COLUMNS = tuple(
    dict.fromkeys(
        column(f.name)
        for record in (RunRow, LegRow, ProgressRow)
        for f in fields(record)
        if str(f.type).startswith("Int64")
    )
)
