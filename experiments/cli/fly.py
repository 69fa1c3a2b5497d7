"""`gateplan fly TRACK`: plan the race, build the verified trajectory, fly it in PyBullet.

Exit 0 when the flight succeeds (every gate in order, no collision, landed), 3 when a leg could
not be planned, 4 when the trajectory cannot be made free or the flight fails. The output
helpers here are shared with `gateplan race`.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from experiments.cli.options import add_flight_arguments, add_plan_arguments, settings_from
from planners.errors import OutputError, PlanningError

HELP = "plan, build the trajectory and fly it in PyBullet"
EXIT_FLIGHT_FAILED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", help="track file (native TOML, safe-control-gym YAML, lsy "
                        "TOML) or a shipped track's name")
    add_common_arguments(parser)
    parser.add_argument("--json", metavar="OUT", help="write the flight summary as JSON")
    parser.add_argument("--states", metavar="FILE", help="write the flown states as CSV")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Planning and flight options shared by `fly` and `race`."""
    add_plan_arguments(parser)
    add_flight_arguments(parser)


def write_json(path: str, data: dict) -> None:
    try:
        Path(path).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    except OSError as e:
        raise OutputError(f"{path}: cannot write ({e.strerror})") from None


def write_states(path: str, result) -> None:
    try:
        result.states.to_csv(path, index=False, float_format="%.6g")
    except OSError as e:
        raise OutputError(f"{path}: cannot write ({e.strerror})") from None


def summary_lines(result) -> list[str]:
    d = result
    lap = f"{d.lap_time_s:.2f} s" if d.lap_time_s is not None else "-"
    crashes = ", ".join(f"{c['body']} at {c['time_s']:.2f} s" for c in d.collisions) or "none"
    return [
        f"  success          {'yes' if d.success else 'NO: ' + d.failure}",
        f"  gates passed     {d.gates_passed} of {d.order}",
        f"  lap time         {lap}  (planned {d.planned_lap_s:.2f} s, trajectory "
        f"{d.planned_duration_s:.2f} s)",
        f"  tracking error   max {d.max_tracking_error_m:.3f} m, mean "
        f"{d.mean_tracking_error_m:.3f} m",
        f"  clearance        planned {d.min_clearance_m:.3f} m (inflated parts), "
        f"flown {d.flown_clearance_m:.3f} m (real parts)",
        f"  collisions       {crashes}",
        f"  landed           {'yes' if d.landed else 'no'}  (flight {d.flight_time_s:.2f} s)",
    ] + [f"  replan           t={r.time_s:.2f} s after seeing {r.trigger} at {r.distance_m:.2f} "
         f"m: {1e3 * r.latency_s:.1f} ms, {r.legs} legs{' FAILED' if r.failure else ''}"
         for r in getattr(d, "replans", ())]


def run(args: argparse.Namespace) -> int:
    from experiments.loading import load_track
    from experiments.pipeline import race

    for out in (args.json, args.states):
        if out and not Path(out).resolve().parent.is_dir():
            raise OutputError(f"{out}: folder {Path(out).resolve().parent} does not exist")
    settings = settings_from(args)
    track = load_track(args.track, settings.plan.approach)
    result = race(track, settings)
    plan = result.plan
    if not plan.solved:
        raise PlanningError(f"{args.track}: planning failed: {plan.failure}")
    flight = result.flight
    if args.json:
        write_json(args.json, flight.to_dict())
    if args.states:
        write_states(args.states, flight)
    f = settings.flight
    print(f"{track.name}: {plan.planner}, seed {plan.seed}, v_max {f.v_max:g} m/s, "
          f"a_max {f.a_max:g} m/s^2, {f.scaling} scaling")
    print("\n".join(summary_lines(flight)))
    return 0 if flight.success else EXIT_FLIGHT_FAILED
