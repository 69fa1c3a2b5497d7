"""Is a sweep's planning time the planner's? `python -m experiments.perf.fairness`.

Runs one small sweep (`gateplan bench`'s own library, default isolation) per worker count, and
plans the same races (tracks x planners x seeds, the same budget) in this one warm process. For
each planner it prints the median race planning time of the sweep against the warm in-process
median, as a ratio (target: <= 1.2x with --workers 1, <= 1.5x with the default workers), and the
median leg-0 time against the median of the other legs (one-time costs land on leg 0).

The tracks are shipped ones that are not the default (held-out-like); the machine may be shared,
so read the ratios, not the seconds, and note the load average printed with them.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from pathlib import Path

TRACKS = ("low-loop.toml", "lsy-level0-native.toml")
PLANNERS = ("biased-rrtstar", "ompl-rrtconnect", "ompl-rrtstar")


def shipped(name: str) -> str:
    from experiments.tracks import default_track_path

    return str(Path(default_track_path()).with_name(name))


def write_config(folder: str, tracks: list[str], planners: list[str], seeds: int, its: int) -> str:
    text = "[bench]\n"
    text += "tracks = [" + ", ".join(f'"{t}"' for t in tracks) + "]\n"
    text += f"seeds = {seeds}\niterations = {its}\nfly = false\n"
    text += "".join(f'\n[[planners]]\nname = "{p}"\n' for p in planners)
    path = os.path.join(folder, "fairness.toml")
    Path(path).write_text(text, encoding="utf-8")
    return path


def sweep(config: str, out: str, workers: int):
    """The sweep's runs and legs tables."""
    from experiments.bench.storage import load_results
    from experiments.bench.sweep import SweepOptions, run_sweep

    run_sweep(SweepOptions(config, out, workers=workers, progress_bar=False, finish=False))
    runs, legs, _ = load_results(out)
    return runs, legs


def in_process(tracks: list[str], planners: list[str], seeds: int, its: int) -> dict:
    """planner -> (race planning times, leg-0 times), planned in this warm process (one
    throw-away race per planner and track first)."""
    from experiments.tracks import load_track
    from planners.race import plan_race

    out: dict = {}
    for planner in planners:
        for path in tracks:
            plan_race(load_track(path), planner, seed=10**6, iterations=its)  # warm
        races, leg0 = [], []
        for path in tracks:
            track = load_track(path)
            for seed in range(seeds):
                plan = plan_race(track, planner, seed=seed, iterations=its)
                races.append(sum(r.time_s for r in plan.results))
                leg0.append(plan.results[0].time_s)
        out[planner] = (races, leg0)
    return out


def median(xs) -> float:
    xs = [float(x) for x in xs]
    return statistics.median(xs) if xs else float("nan")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS))
    args = ap.parse_args(argv)
    tracks = [shipped(t) for t in TRACKS]
    print(
        f"fairness: {len(tracks)} tracks ({', '.join(TRACKS)}), {len(args.planners)} planners, "
        f"{args.seeds} seeds, {args.iterations} iterations per leg; {os.cpu_count()} cores. "
        "In-process passes run just before and after each sweep (pooled), so both see the "
        "same load."
    )
    with tempfile.TemporaryDirectory(prefix="gateplan-fairness-") as tmp:
        config = write_config(tmp, tracks, args.planners, args.seeds, args.iterations)
        for workers in args.workers:
            load0 = os.getloadavg()[0]
            before = in_process(tracks, args.planners, args.seeds, args.iterations)
            runs, legs = sweep(config, os.path.join(tmp, f"w{workers}"), workers)
            after = in_process(tracks, args.planners, args.seeds, args.iterations)
            print(
                f"\n--workers {workers} (load average {load0:.2f} -> {os.getloadavg()[0]:.2f}): "
                "median race planning time and leg 0's, bench / warm in-process"
            )
            print(
                f"{'planner':<18}{'bench ms':>10}{'warm ms':>10}{'ratio':>8}"
                f"{'leg0 bench ms':>15}{'leg0 warm ms':>14}{'ratio':>8}{'warmup ms':>11}"
            )
            for planner in args.planners:
                ok = runs[(runs["planner"] == planner) & (runs["status"] == "ok")]
                b = median(ok["planning_time_s"])
                w = median(before[planner][0] + after[planner][0])
                pl = legs[(legs["planner"] == planner) & (legs["leg"] == 0)]
                b0 = median(pl["time_s"])
                w0 = median(before[planner][1] + after[planner][1])
                wu = median(ok["warmup_s"]) if "warmup_s" in ok else float("nan")
                print(
                    f"{planner:<18}{b * 1e3:>10.2f}{w * 1e3:>10.2f}{b / w:>8.2f}x"
                    f"{b0 * 1e3:>15.3f}{w0 * 1e3:>14.3f}{b0 / w0:>8.2f}x{wu * 1e3:>11.1f}"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
