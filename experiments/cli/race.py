"""`gateplan race [TRACK]`: the main job, end to end, on the default track unless given one.

Validate the track, plan every leg, build and verify the trajectory, fly it (takeoff, tracking,
land), print a short summary and write a run folder: plan.json, flight.json, states.csv and the
plots top.png, 3d.png, speed_error.png (and speed_by_method.png, the racing line's speed beside
the spline of the same plan, with `--trajectory time-optimal`). Exit codes as `gateplan fly`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from experiments.cli.fly import (
    EXIT_FLIGHT_FAILED,
    add_common_arguments,
    check_outputs,
    summary_lines,
    write_states,
)
from experiments.cli.options import settings_from
from experiments.cli.progress import PlanProgress, add_progress_argument, wanted
from experiments.names import slug
from experiments.outputs import write_json
from planners.errors import ConfigError, PlanningError

HELP = "the main job: validate, plan, fly and report (default track if none given)"
# What a run folder holds: --force replaces a folder of these files only (never a user's own)
RUN_FILES = frozenset(
    {
        "trials.json",
        "plan.json",
        "flight.json",
        "states.csv",
        "top.png",
        "3d.png",
        "speed_error.png",
        "speed_by_method.png",
    }
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "track",
        nargs="?",
        help="track file or shipped track name (default: the embedded AER1217 track)",
    )
    add_common_arguments(parser)
    add_progress_argument(parser)
    parser.add_argument(
        "--out",
        metavar="DIR",
        help="run folder (default runs/race-<track>-<planner>-seed<N>); an "
        "existing one is refused unless --force (which replaces it whole)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument(
        "--trials",
        type=int,
        metavar="N",
        help="Monte Carlo: fly N true tracks drawn for the seed (trials 0..N-1) "
        "and print the success rate and lap statistics (trials.json)",
    )
    parser.add_argument(
        "--min-success",
        type=float,
        metavar="P",
        help="with --trials: exit 5 when the success rate is below P (0..1), as lsy's "
        "evaluator stops below 0.5",
    )


def _row(name: str, secs: float, what: str) -> None:
    """A stage line, on stderr at once as the stage ends (a long plan is not a silent one);
    a bare line when `name` is empty."""
    line = f"  {name:<11} {secs:6.2f} s  {what}" if name else what
    print(line, file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from experiments.outputs import RunFolder
    from experiments.pipeline import race
    from experiments.tracks import default_track_path, load_track

    settings = settings_from(args)
    if args.trials is not None:
        from experiments.settings import MAX_TRIALS

        if not 1 <= args.trials <= MAX_TRIALS:
            raise ConfigError(f"--trials: expected 1 <= N <= {MAX_TRIALS}, got {args.trials}")
    min_success = None
    if args.min_success is not None:
        from experiments.settings import TrialSettings, validate

        if args.trials is None:
            raise ConfigError("--min-success: judges a trial set: give --trials N too")
        min_success = validate(
            TrialSettings,
            {"min_success": args.min_success},
            "",
            names={"min_success": "--min-success"},
        ).min_success
    path = args.track or default_track_path()
    settings.flight.check()  # e.g. the video's format, before any folder is touched
    check_outputs(args, {"--video": args.video})
    t0 = time.perf_counter()
    track = load_track(path, settings.plan.approach)
    checked = time.perf_counter() - t0
    p = settings.plan
    out = Path(args.out or f"runs/race-{slug(track.name)}-{slug(p.planner)}-seed{p.seed}")
    folder = RunFolder(out, args.force, RUN_FILES)  # checked before any work
    print(f"gateplan race: {track.name}", flush=True)  # the summary's header, on stdout
    _row("validate", checked, f"{len(track.gates)} gates, order {list(track.order)}")

    from planners.legs import race_legs

    bar = PlanProgress(wanted(args), len(race_legs(track, p.approach)), p.time_limit)

    def on_stage(stage) -> None:
        v = stage.value
        if stage.name == "warmup":
            _row("warmup", stage.seconds, "one-time costs of this process (not in the plan's time)")
        elif stage.name == "plan":
            bar.stop()
            write_json(folder.path("plan.json"), v.to_dict())
            solved = sum(r.solved for r in v.results)
            _row(
                "plan",
                stage.seconds,
                f"{v.planner}: {solved}/{len(v.legs)} legs, {v.length:.2f} m"
                if v.solved
                else f"FAILED: {v.failure}",
            )
            if v.solved and args.trials is None:
                bar.next_stage(*trajectory_stage(settings.flight))
        elif stage.name == "trajectory":
            bar.stop()
            _row(
                "trajectory",
                stage.seconds,
                f"{method_label(v)}, {v.duration:.2f} s, clearance "
                f"{v.min_clearance_m:.3f} m ({v.nearest_part})",
            )
        else:
            _row("flight", stage.seconds, "success" if v.success else f"FAILED: {v.failure}")

    if args.trials is not None:
        with folder:
            code = _trials(track, settings, args.trials, folder, min_success)
        print(f"  run folder  {out}")
        return code
    # The run is written into a staging folder that replaces `out` whole at the end (a failed
    # plan is still kept: it is the result); Ctrl-C or a crash leaves the previous run.
    with folder, bar:
        result = race(track, settings, on_stage=on_stage)
        if not result.plan.solved:
            raise PlanningError(
                f"{path}: planning failed: {result.plan.failure} (plan written to {out})"
            )
        flight = result.flight
        write_json(folder.path("flight.json"), flight.to_dict())
        write_states(folder.path("states.csv"), flight)
        if not args.no_plots:
            from experiments.plots.race import plot_race

            t0 = time.perf_counter()
            written = plot_race(result.plan, flight, folder.staging)
            written += _speed_by_method(result, settings, folder.staging)
            _row("plots", time.perf_counter() - t0, ", ".join(Path(w).name for w in written))
    _row("", 0.0, f"  run folder  {out}")
    print("\n".join(summary_lines(flight)))
    return 0 if flight.success else EXIT_FLIGHT_FAILED


def trajectory_stage(flight) -> tuple[str, None]:
    """The progress bar's text while the trajectory is made (elapsed time only: the line's
    bound is CPU time, and `--refine` has none)."""
    if flight.method != "time-optimal":
        return "trajectory (spline)", None
    return ("trajectory (racing line, then CasADi)" if flight.refine else
            "trajectory (racing line)"), None  # fmt: skip


def method_label(traj) -> str:
    """The method that made `traj` (the stage line): a time-optimal request that fell back to
    the spline says so."""
    info = traj.info or {}
    if traj.method == "time-optimal":
        return "racing line"
    if info.get("requested") == "time-optimal":
        return "spline (the racing line fell back)"
    return f"spline, {traj.scaling}"


def _speed_by_method(result, settings, out_dir: Path) -> list[str]:
    """speed_by_method.png when the race flew the racing line: its speed along the line beside
    the spline's for the same plan and limits (built here; it is the line's initial guess)."""
    from collision.world import World
    from experiments.plots.race import plot_speed_by_method
    from planners.motion.racing_types import METHOD
    from planners.motion.trajectory import build_trajectory

    traj = result.trajectory
    if traj is None or traj.method != METHOD:  # the spline, or the line fell back to it
        return []
    from experiments.pipeline import flown_plan

    plan = result.plan
    world = World.from_track(plan.track)
    spline = build_trajectory(
        flown_plan(plan, world, settings.flight),
        world,
        settings.flight.trajectory.model_copy(update={"method": "spline"}),
    )
    return [
        plot_speed_by_method(
            {"spline": spline, METHOD: traj},
            out_dir / "speed_by_method.png",
            f"{plan.track.name}: speed along the line by method",
        )
    ]


EXIT_BELOW_MIN_SUCCESS = 5


def _trials(track, settings, n: int, folder, min_success: float | None = None) -> int:
    """Trials 0..n-1 of the seed, one line each, then the summary; trials.json in the run.
    Exit 5 (one line) when the success rate is below `min_success`."""
    from experiments.pipeline import race_trials
    from experiments.trials import summarize, summary_text, trial_row

    rows = []
    batched = settings.flight.sim == "crazyflow"
    if batched:  # n worlds in one crazyflow child (experiments.pipeline.race_trials)
        t0 = time.perf_counter()
        results = race_trials(track, settings, range(n))
        how = "together, each replanning" if settings.uncertainty == "replan" else "as one batch"
        _row("trials", time.perf_counter() - t0, f"{n} worlds flown in crazyflow {how}")
    for k in range(n):
        t0 = time.perf_counter()
        result = results[k] if batched else race_trials(track, settings, [k])[0]
        row = trial_row(k, result)
        rows.append(row)
        lap = f"lap {row['lap_time_s']:.3f} s" if row["success"] else f"FAILED: {row['failure']}"
        _row(f"trial {k}", time.perf_counter() - t0, f"{lap}, {row['replans']} replans")
    summary = summarize(rows)
    write_json(
        folder.path("trials.json"),
        {
            "track": track.name,
            "sim": settings.flight.sim,
            "uncertainty": settings.uncertainty,
            "seed": settings.plan.seed,
            "latency": settings.flight.latency,
            "min_success": min_success,
            "summary": summary,
            "trials": rows,
        },
    )
    print("\n".join(summary_text(summary)))
    if min_success is not None and summary["success_rate"] < min_success:
        print(
            f"gateplan race: success {summary['successes']}/{summary['trials']} = "
            f"{100 * summary['success_rate']:.1f} % is below --min-success "
            f"{100 * min_success:g} % (exit {EXIT_BELOW_MIN_SUCCESS})",
            file=sys.stderr,
        )
        return EXIT_BELOW_MIN_SUCCESS
    return 0 if summary["successes"] else EXIT_FLIGHT_FAILED
