"""`gateplan race [TRACK]`: the main job, end to end, on the default track unless given one.

Validate the track, plan every leg, build and verify the trajectory, fly it (takeoff, tracking,
land), print a short summary and write a run folder: plan.json, flight.json, states.csv and the
plots top.png, 3d.png, speed_error.png. Exit codes as `gateplan fly`.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

from experiments.cli.fly import (
    EXIT_FLIGHT_FAILED,
    EXIT_UNSOLVED,
    add_common_arguments,
    check_outputs,
    plan_for,
    run_options,
    summary_lines,
    write_json,
    write_states,
)
from experiments.errors import UserError

HELP = "the main job: validate, plan, fly and report (default track if none given)"
# What a run folder holds: --force replaces a folder of these files only (never a user's own)
RUN_FILES = frozenset({"plan.json", "flight.json", "states.csv", "top.png", "3d.png",
                       "speed_error.png"})


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", nargs="?", help="track file (default: the embedded AER1217 track)")
    add_common_arguments(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="run folder (default runs/race-<track>-<planner>-seed<N>); an "
                             "existing one is refused unless --force (which replaces it whole)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "track"


def run(args: argparse.Namespace) -> int:
    from experiments.flight import flight_to_dict, fly_trajectory
    from experiments.outputs import RunFolder
    from experiments.tracks import default_track_path
    from experiments.validate import load_valid_track
    from planners.errors import GateplanError
    from planners.race import plan_to_dict
    from planners.trajectory import build_trajectory

    path = args.track or default_track_path()
    check_outputs(args, {"--video": args.video})
    t0 = time.perf_counter()
    track = load_valid_track(path)
    checked = time.perf_counter() - t0
    planner, _, seed, *_ = run_options(args)  # the folder's name, before any work
    out = Path(args.out or f"runs/race-{_slug(track.name)}-{_slug(planner)}-seed{seed}")
    folder = RunFolder(out, args.force, RUN_FILES, keep_on=(GateplanError, UserError))
    print(f"gateplan race: {track.name}", file=sys.stderr, flush=True)
    stage("validate", checked,
          f"{len(track.gates)} gates, order {list(track.order)}")
    with folder:
        t0 = time.perf_counter()
        plan, world, settings = plan_for(track, args)
        write_json(folder.path("plan.json"), plan_to_dict(plan))
        solved = sum(r.solved for r in plan.results)
        stage("plan", time.perf_counter() - t0,
              f"{plan.planner}: {solved}/{len(plan.legs)} legs, {plan.length:.2f} m"
              if plan.solved else f"FAILED: {plan.failure}")
        if not plan.solved:
            raise UserError(f"{path}: planning failed: {plan.failure} (plan written to {out})",
                            EXIT_UNSOLVED)

        t0 = time.perf_counter()
        traj = build_trajectory(plan, world, v_max=settings.v_max, a_max=settings.a_max,
                                max_spacing=settings.max_spacing, scaling=settings.scaling,
                                gain=settings.gain)
        stage("trajectory", time.perf_counter() - t0,
              f"{traj.scaling}, {traj.duration:.2f} s, clearance "
              f"{traj.min_clearance_m:.3f} m ({traj.nearest_part})")

        t0 = time.perf_counter()
        result = fly_trajectory(traj, track, settings)
        stage("flight", time.perf_counter() - t0,
              "success" if result.success else f"FAILED: {result.failure}")
        write_json(folder.path("flight.json"), flight_to_dict(result))
        write_states(folder.path("states.csv"), result)

        if not args.no_plots:
            from experiments.plots.race import plot_race

            t0 = time.perf_counter()
            plot_race(plan, result, folder.staging)
            stage("plots", time.perf_counter() - t0, "top.png, 3d.png, speed_error.png")
    print(f"  run folder  {out}", file=sys.stderr, flush=True)
    print("\n".join(summary_lines(result)))
    return 0 if result.success else EXIT_FLIGHT_FAILED


def stage(name: str, seconds: float, what: str) -> None:
    """One line per finished stage, on stderr at once (a long plan is not a silent one)."""
    print(f"  {name:<11} {seconds:6.2f} s  {what}", file=sys.stderr, flush=True)
