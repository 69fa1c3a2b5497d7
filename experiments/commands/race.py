"""`gateplan race [TRACK]`: the main job, end to end, on the default track unless given one.

Validate the track, plan every leg, build and verify the trajectory, fly it (takeoff, tracking,
land), print a short summary and write a run folder: plan.json, flight.json, states.csv and the
plots top.png, 3d.png, speed_error.png. Exit codes as `gateplan fly`.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

from experiments.commands.fly import (
    EXIT_FLIGHT_FAILED,
    EXIT_UNSOLVED,
    add_common_arguments,
    plan_for,
    summary_lines,
    write_json,
    write_states,
)
from experiments.errors import UserError

HELP = "the main job: validate, plan, fly and report (default track if none given)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", nargs="?", help="track file or a shipped track's name, e.g. "
                        "forest (default: the embedded AER1217 track)")
    add_common_arguments(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="run folder (default runs/race-<track>-<planner>-seed<N>)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "track"


def run(args: argparse.Namespace) -> int:
    from experiments.flight import flight_to_dict, fly_trajectory
    from experiments.tracks import default_track_path, load_track
    from planners.race import plan_to_dict
    from planners.trajectory import build_trajectory

    path = args.track or default_track_path()
    rows: list[tuple[str, float, str]] = []
    t0 = time.perf_counter()
    track = load_track(path)
    rows.append(("validate", time.perf_counter() - t0, f"{len(track.gates)} gates, order "
                 f"{list(track.order)}"))

    t0 = time.perf_counter()
    plan, world, settings = plan_for(track, args)
    out = Path(args.out or f"runs/race-{_slug(track.name)}-{_slug(plan.planner)}-seed{plan.seed}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"--out {out}: cannot create the folder ({e.strerror})") from None
    write_json(str(out / "plan.json"), plan_to_dict(plan))
    solved = sum(r.solved for r in plan.results)
    rows.append(("plan", time.perf_counter() - t0,
                 f"{plan.planner}: {solved}/{len(plan.legs)} legs, {plan.length:.2f} m"
                 if plan.solved else f"FAILED: {plan.failure}"))
    if not plan.solved:
        _print(track, rows, out)
        raise UserError(f"{path}: planning failed: {plan.failure} (plan written to {out})",
                        EXIT_UNSOLVED)

    t0 = time.perf_counter()
    traj = build_trajectory(plan, world, v_max=settings.v_max, a_max=settings.a_max,
                            max_spacing=settings.max_spacing, scaling=settings.scaling,
                            gain=settings.gain)
    rows.append(("trajectory", time.perf_counter() - t0,
                 f"{traj.scaling}, {traj.duration:.2f} s, clearance {traj.min_clearance_m:.3f} m"
                 f" ({traj.nearest_part})"))

    t0 = time.perf_counter()
    result = fly_trajectory(traj, track, settings)
    rows.append(("flight", time.perf_counter() - t0,
                 "success" if result.success else f"FAILED: {result.failure}"))
    write_json(str(out / "flight.json"), flight_to_dict(result))
    write_states(str(out / "states.csv"), result)

    if not args.no_plots:
        from experiments.race_plots import plot_race

        t0 = time.perf_counter()
        plot_race(plan, result, out)
        rows.append(("plots", time.perf_counter() - t0, "top.png, 3d.png, speed_error.png"))
    _print(track, rows, out)
    print("\n".join(summary_lines(result)))
    return 0 if result.success else EXIT_FLIGHT_FAILED


def _print(track, rows, out: Path) -> None:
    print(f"gateplan race: {track.name}")
    for name, secs, what in rows:
        print(f"  {name:<11} {secs:6.2f} s  {what}")
    print(f"  run folder  {out}")
