"""`gateplan fly TRACK`: plan the race, build the verified trajectory, fly it in PyBullet.

Exit 0 when the flight succeeds (every gate in order, no collision, landed), 3 when a leg could
not be planned, 4 when the trajectory cannot be made free or the flight fails. The output
helpers here are shared with `gateplan race`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from experiments.cli.options import add_flight_arguments, add_plan_arguments, settings_from
from planners.errors import PlanningError

HELP = "plan, build the trajectory and fly it in PyBullet"
EXIT_FLIGHT_FAILED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "track",
        help="track file (native TOML, safe-control-gym YAML, lsy TOML) or a shipped track's name",
    )
    add_common_arguments(parser)
    parser.add_argument("--json", metavar="OUT", help="write the flight summary as JSON")
    parser.add_argument("--states", metavar="FILE", help="write the flown states as CSV")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Planning and flight options shared by `fly` and `race`."""
    add_plan_arguments(parser)
    add_flight_arguments(parser)
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace existing outputs (otherwise an existing one is refused)",
    )


def write_states(path: str | Path, result) -> None:
    from experiments.outputs import write_table

    write_table(result.states, path, float_format="%.6g")


def check_outputs(args: argparse.Namespace, flags: dict[str, str | None]) -> None:
    """Before any work: every file output can be written and replaces nothing unless --force."""
    from experiments.outputs import check_file_out

    for flag, path in flags.items():
        if path:
            check_file_out(path, args.force, flag)


def landed_text(result) -> str:
    if result.landed:
        return "yes"
    return "no (crashed)" if result.crashed else "no"


def summary_lines(result) -> list[str]:
    from experiments.flight.sensing import cause

    d = result
    lap = f"{d.lap_time_s:.2f} s" if d.lap_time_s is not None else "-"
    crashes = ", ".join(f"{c['body']} at {c['time_s']:.2f} s" for c in d.collisions) or "none"
    return [
        f"  success          {'yes' if d.success else 'NO: ' + d.failure}",
        f"  gates passed     {d.gates_passed} of {d.order}",
        f"  lap time         {lap}  (planned {d.planned_lap_s:.2f} s, trajectory "
        f"{d.planned_duration_s:.2f} s)",
        "  race time        "
        + (f"{d.race_time_s:.2f} s" if getattr(d, "race_time_s", None) is not None else "-")
        + "  (from the first control step on the ground to the last gate)",
        f"  tracking error   max {d.max_tracking_error_m:.3f} m, mean "
        f"{d.mean_tracking_error_m:.3f} m",
        f"  clearance        planned {d.min_clearance_m:.3f} m (inflated parts), "
        f"flown {d.flown_clearance_m:.3f} m (real parts)",
        f"  collisions       {crashes}",
        f"  landed           {landed_text(d)}  (flight {d.flight_time_s:.2f} s)",
    ] + [
        f"  replan           t={r.time_s:.2f} s {cause(r.trigger, r.distance_m)}: "
        f"{1e3 * r.latency_s:.1f} ms, {r.legs} legs{' FAILED' if r.failure else ''}"
        + (", racing line" if getattr(r, "method", "") == "time-optimal" else "")
        + (
            f", {_flown(getattr(r, 'method', ''))} ({r.line_fallback})"
            if getattr(r, "line_fallback", "")
            else ""
        )
        + (
            f"; its line, done after the wait, took over at t={r.later_s:.2f} s"
            if getattr(r, "later_s", None) is not None
            else ""
        )
        for r in getattr(d, "replans", ())
    ]


def _flown(method: str) -> str:
    """What a replan that did not fly a new line flew: the spline, or the current trajectory."""
    return {"kept": "kept", "shifted": "moved onto the gates seen"}.get(method, "spline")


def run(args: argparse.Namespace) -> int:
    from experiments.pipeline import race
    from experiments.tracks import load_track

    settings = settings_from(args)
    track = load_track(args.track, settings.plan.approach)
    # inputs first, then the outputs, all before any planning
    check_outputs(args, {"--json": args.json, "--states": args.states, "--video": args.video})
    result = race(track, settings)
    plan = result.plan
    if not plan.solved:
        raise PlanningError(f"{args.track}: planning failed: {plan.failure}")
    flight = result.flight
    if args.json:
        from experiments.outputs import write_json

        write_json(args.json, flight.to_dict())
    if args.states:
        write_states(args.states, flight)
    f = settings.flight
    print(
        f"{track.name}: {plan.planner}, seed {plan.seed}, v_max {f.v_max:g} m/s, "
        f"a_max {f.a_max:g} m/s^2, {f.scaling} scaling"
    )
    print("\n".join(summary_lines(flight)))
    return 0 if flight.success else EXIT_FLIGHT_FAILED
