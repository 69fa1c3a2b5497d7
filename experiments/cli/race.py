"""`gateplan race [TRACK]`: the main job, end to end, on the default track unless given one.

Validate the track, plan every leg, build and verify the trajectory, fly it (takeoff, tracking,
land), print a short summary and write a run folder: plan.json, flight.json, states.csv and the
plots top.png, 3d.png, speed_error.png. Exit codes as `gateplan fly`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.cli.fly import (
    EXIT_FLIGHT_FAILED,
    add_common_arguments,
    summary_lines,
    write_json,
    write_states,
)
from experiments.cli.options import settings_from
from experiments.names import slug
from planners.errors import OutputError, PlanningError

HELP = "the main job: validate, plan, fly and report (default track if none given)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", nargs="?", help="track file or shipped track name (default: "
                        "the embedded AER1217 track)")
    add_common_arguments(parser)
    parser.add_argument("--out", metavar="DIR",
                        help="run folder (default runs/race-<track>-<planner>-seed<N>)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--trials", type=int, metavar="N",
                        help="Monte Carlo: fly N true tracks drawn for the seed (trials 0..N-1) "
                        "and print the success rate and lap statistics (trials.json)")


def _row(name: str, secs: float, what: str) -> None:
    print(f"  {name:<11} {secs:6.2f} s  {what}", flush=True)


def run(args: argparse.Namespace) -> int:
    from experiments.loading import load_track
    from experiments.pipeline import race
    from experiments.tracks import default_track_path

    settings = settings_from(args)
    path = args.track or default_track_path()
    t0 = time.perf_counter()
    track = load_track(path, settings.plan.approach)
    print(f"gateplan race: {track.name}", flush=True)
    _row("validate", time.perf_counter() - t0, f"{len(track.gates)} gates, order "
         f"{list(track.order)}")
    p = settings.plan
    out = Path(args.out or f"runs/race-{slug(track.name)}-{slug(p.planner)}-seed{p.seed}")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"--out {out}: cannot create the folder ({e.strerror})") from None

    def on_stage(stage) -> None:
        v = stage.value
        if stage.name == "plan":
            write_json(str(out / "plan.json"), v.to_dict())
            solved = sum(r.solved for r in v.results)
            _row("plan", stage.seconds, f"{v.planner}: {solved}/{len(v.legs)} legs, "
                 f"{v.length:.2f} m" if v.solved else f"FAILED: {v.failure}")
        elif stage.name == "trajectory":
            _row("trajectory", stage.seconds, f"{v.scaling}, {v.duration:.2f} s, clearance "
                 f"{v.min_clearance_m:.3f} m ({v.nearest_part})")
        else:
            _row("flight", stage.seconds, "success" if v.success else f"FAILED: {v.failure}")

    if args.trials is not None:
        return _trials(track, settings, args.trials, out)
    result = race(track, settings, on_stage=on_stage)
    if not result.plan.solved:
        print(f"  run folder  {out}")
        sys.stdout.flush()
        raise PlanningError(f"{path}: planning failed: {result.plan.failure} (plan written to "
                            f"{out})")
    flight = result.flight
    write_json(str(out / "flight.json"), flight.to_dict())
    write_states(str(out / "states.csv"), flight)
    if not args.no_plots:
        from experiments.plots.race import plot_race

        t0 = time.perf_counter()
        plot_race(result.plan, flight, out)
        _row("plots", time.perf_counter() - t0, "top.png, 3d.png, speed_error.png")
    print(f"  run folder  {out}")
    print("\n".join(summary_lines(flight)))
    return 0 if flight.success else EXIT_FLIGHT_FAILED



def _trials(track, settings, n: int, out: Path) -> int:
    """Trials 0..n-1 of the seed, one line each, then the summary; trials.json in `out`."""
    from experiments.pipeline import race
    from experiments.settings import MAX_TRIALS
    from experiments.trials import summarize, summary_text, trial_row
    from planners.errors import ConfigError

    if not 1 <= n <= MAX_TRIALS:
        raise ConfigError(f"--trials: expected 1 <= N <= {MAX_TRIALS}, got {n}")
    rows = []
    for k in range(n):
        t0 = time.perf_counter()
        result = race(track, settings.model_copy(update={"trial": k}))
        row = trial_row(k, result)
        rows.append(row)
        lap = f"lap {row['lap_time_s']:.3f} s" if row["success"] else f"FAILED: {row['failure']}"
        _row(f"trial {k}", time.perf_counter() - t0, f"{lap}, {row['replans']} replans")
    summary = summarize(rows)
    write_json(str(out / "trials.json"), {"track": track.name,
                                          "uncertainty": settings.uncertainty,
                                          "seed": settings.plan.seed, "summary": summary,
                                          "trials": rows})
    print(f"  run folder  {out}")
    print("\n".join(summary_text(summary)))
    return 0 if summary["successes"] else EXIT_FLIGHT_FAILED
