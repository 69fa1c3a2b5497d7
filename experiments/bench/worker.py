"""One run, start to finish, inside the process that isolates it: plan the race, maybe fly it.

`execute_run` turns a `RunSpec` into a record (plain JSON-able dicts: the run row, one row per
leg, the progress samples). It is run in a fresh process per run (see `isolation`), and also as
`python -m experiments.bench.worker SPEC.json RESULT.json` when a subprocess is wanted (Dask).
"""

from __future__ import annotations

import json
import math
import os
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from experiments.bench.records import LegRow, ProgressRow, RunRow, as_row
from experiments.bench.spec import RunSpec
from experiments.outputs import write_json

# Columns that measure time or the machine, not the result: they differ between repeats.
TIMING_COLUMNS = (
    "warmup_s",
    "planning_time_s",
    "first_solution_s",
    "worker_time_s",
    "cpu_s",
    "elapsed_s",
    "max_rss_mb",
    "time_s",
)


def _f(x: Any) -> float:
    return float("nan") if x is None else float(x)


def base_row(spec: RunSpec) -> dict:
    return {
        "run_id": spec.run_id,
        "index": spec.index,
        "track": spec.track_name,
        "track_path": spec.track_path,
        "label": spec.label,
        "planner": spec.planner,
        "params": json.dumps(dict(spec.params), sort_keys=True),
        "seed": spec.seed,
        "iterations_budget": spec.iterations,
        "time_limit_budget": spec.time_limit,
        "fly": spec.fly,
        "uncertainty": spec.uncertainty,
        "trial": spec.trial,
        "trajectory": spec.race.flight.method,
        "sim": spec.race.flight.sim,
    }


def failure_record(spec: RunSpec, reason: str, elapsed_s: float = math.nan) -> dict:
    """The record of a run that did not finish: crashed, hung or raised."""
    row = RunRow(**base_row(spec), failure=reason, elapsed_s=elapsed_s)
    return {"run": as_row(row), "legs": [], "progress": []}


def load_spec_track(spec: RunSpec):
    """The track of the spec: from its path when that file still has the same content, else
    from the text carried in the spec (a remote worker does not have the file)."""
    from experiments.tracks import load_track

    p = Path(spec.track_path)
    if p.is_file() and p.read_text(encoding="utf-8") == spec.track_text:
        return load_track(p)
    # A private folder (mkdtemp: a fresh random name, mode 0700), never a predictable path in
    # the shared temp folder, where another user could plant a symlink or a different track.
    folder = tempfile.mkdtemp(prefix="gateplan-track-")
    try:
        local = Path(folder) / p.name
        with open(local, "x", encoding="utf-8") as f:
            f.write(spec.track_text)
        return load_track(local)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def leg_rows(spec: RunSpec, plan) -> tuple[list[dict], list[dict]]:
    legs, progress = [], []
    trivial = plan.trivial or (False,) * len(plan.legs)
    for leg, res, flat in zip(plan.legs, plan.results, trivial, strict=True):
        row = LegRow(
            run_id=spec.run_id,
            track=spec.track_name,
            label=spec.label,
            planner=spec.planner,
            seed=spec.seed,
            leg=leg.index,
            from_=leg.from_label,
            to=leg.to_label,
            solved=bool(res.solved),
            length=_f(res.length),
            time_s=_f(res.time_s),
            first_solution_s=_f(res.first_solution_s),
            iterations=int(res.iterations),
            collision_checks=int(res.collision_checks),
            nodes=int(res.nodes),
            failure=res.failure or "",
            waypoints=json.dumps(res.waypoints.tolist()),
            trivial=bool(flat),
        )
        legs.append(as_row(row))
        for t, it, cost in res.progress:
            sample = ProgressRow(
                run_id=spec.run_id,
                track=spec.track_name,
                label=spec.label,
                seed=spec.seed,
                leg=leg.index,
                time_s=_f(t),
                iterations=int(it),
                best_cost=_f(cost),
            )
            progress.append(as_row(sample))
    return legs, progress


def trajectory_row(trajectory) -> dict:
    """The trajectory's method as made (a time-optimal request that fell back says spline),
    and the racing line's point-mass bound, lap ratio and solve time (NaN for the spline)."""
    info = (trajectory.info or {}) if trajectory is not None else {}
    return {
        "trajectory_made": trajectory.method if trajectory is not None else "",
        "trajectory_fallback": str(info.get("fallback", "")),
        "point_mass_lap_s": _f(info.get("point_mass_lap_s")),
        "lap_ratio": _f(info.get("ratio")),
        "trajectory_solve_cpu_s": _f(info.get("total_cpu_s")),
    }


def flight_row(result) -> dict:
    return {
        "flown": True,
        "flight_success": bool(result.success),
        "lap_time_s": _f(result.lap_time_s),
        "flight_time_s": _f(result.flight_time_s),
        "planned_duration_s": _f(result.planned_duration_s),
        "max_tracking_error_m": _f(result.max_tracking_error_m),
        "mean_tracking_error_m": _f(result.mean_tracking_error_m),
        "min_clearance_m": _f(result.min_clearance_m),
        "gates_passed": json.dumps(list(result.gates_passed)),
        "collisions": len(result.collisions),
        "flight_failure": result.failure or "",
        "replans": len(result.replans),
        "max_replan_latency_s": _f(result.max_replan_latency_s),
        "flown_path": _flown_path(result.states),
    }


FLOWN_EVERY = 4  # control steps between the flown path's points in the runs table


def _flown_path(states) -> str:
    """The track phase's flown x, y (every FLOWN_EVERY control steps, mm) as JSON."""
    t = states[states.phase == "track"].iloc[::FLOWN_EVERY]
    return json.dumps(np.round(t[["x", "y"]].to_numpy(float), 3).tolist())


def execute_run(spec: RunSpec) -> dict:
    """Plan (and fly) one run in this process; returns its record. Exceptions propagate."""
    from experiments.bench.config import import_plugins

    t0 = time.perf_counter()
    import_plugins(spec.plugins)
    from collision import World
    from experiments.pipeline import race

    track = load_spec_track(spec)
    world = World.from_track(track if spec.uncertainty == "inflate" else track.nominal())
    result = race(track, spec.race, world=world, until="flight" if spec.fly else "plan")
    plan = result.plan
    legs, progress = leg_rows(spec, plan)
    solved = [r.solved for r in plan.results]
    failure = ""
    for leg, res in zip(plan.legs, plan.results, strict=True):
        if not res.solved:
            why = res.failure or "not solved"
            failure = f"leg {leg.index} ({leg.from_label} -> {leg.to_label}): {why}"
            break
    first = [r.first_solution_s for r in plan.results]
    row = {
        **base_row(spec),
        "status": "ok",
        "solved": bool(plan.solved),
        "legs": len(plan.legs),
        "legs_solved": int(sum(solved)),
        "length": _f(plan.length),
        "planning_time_s": float(sum(r.time_s for r in plan.results)),
        # the process's one-time costs, paid before leg 0's clock (never in the times)
        "warmup_s": float(plan.warmup_s),
        # The time a complete race path first exists, had each leg stopped at its first path.
        "first_solution_s": float(sum(first)) if all(solved) else math.nan,
        "iterations": int(sum(r.iterations for r in plan.results)),
        "collision_checks": int(sum(r.collision_checks for r in plan.results)),
        "nodes": int(sum(r.nodes for r in plan.results)),
        "waypoints": json.dumps(plan.waypoints.tolist()),
        **trajectory_row(result.trajectory),
    }
    if result.flight is not None:
        f = flight_row(result.flight)
        flight_failure = f.pop("flight_failure")
        row.update(f)
        row["race_time_s"] = _f(result.flight.race_time_s)
        if not f["flight_success"] and not failure:
            failure = f"flight: {flight_failure or 'failed'}"
    elif spec.fly and not failure:
        failure = "not flown: the race is not solved"
    row["failure"] = failure
    row["success"] = bool(result.success) if spec.fly else bool(plan.solved)
    row["worker_time_s"] = time.perf_counter() - t0
    row["elapsed_s"] = math.nan  # filled in by the parent, which sees the isolation overhead
    usage = resource.getrusage(resource.RUSAGE_SELF)  # this process only: it is the run's own
    row["cpu_s"] = usage.ru_utime + usage.ru_stime
    row["max_rss_mb"] = usage.ru_maxrss / 1024.0
    return {"run": as_row(RunRow(**row)), "legs": legs, "progress": progress}


def run_and_write(spec: RunSpec, result_path: str) -> None:
    """Run, write the record (an exception becomes a failure record), flush."""
    try:
        record = execute_run(spec)
    except Exception as e:  # any planner error is data for the sweep, not a crash of it
        record = failure_record(spec, f"exception: {type(e).__name__}: {e}")
    write_json(result_path, record, indent=None)  # compact; readers never see half a file
    sys.stdout.flush()
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    """`python -m experiments.bench.worker SPEC.json RESULT.json`"""
    from experiments.bench.child import child_setup

    argv = sys.argv[1:] if argv is None else argv
    spec_path, result_path = argv
    child_setup(None)
    spec = RunSpec.from_dict(json.loads(Path(spec_path).read_text(encoding="utf-8")))
    run_and_write(spec, result_path)
    os._exit(0)  # skip interpreter teardown: some OMPL planners crash in their destructors


if __name__ == "__main__":
    sys.exit(main())
