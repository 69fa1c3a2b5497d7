"""Planner benchmark: every leg of a track, the same wall-time budget per leg, any planners.

    python -m experiments.perf.planners [--track FILE] [--time 1.0] [--seeds 3]
                                         [--planners biased-rrtstar,ompl-rrtstar,...|all]
    python -m experiments.perf.planners --targets [--seeds 3] [--race-seeds 10]
                                         [--reference-time 3.0]
    python -m experiments.perf.planners --compile

`--targets` prints issue 9's planner figures (`experiments.perf.planner_targets`): microseconds per
iteration and iterations per second of ours (compiled) beside OMPL's planners on the same
forest legs, as ratios against OMPL RRT*; time to first solution against OMPL RRTConnect on
every shipped track; the whole forest race with no budget (the convergence rule) against the
best length BIT* and Informed RRT* reach with `--reference-time` seconds per leg and simplify.

`--compile` prints what the first race of a fresh process costs (import, the forest track,
`plan_race` with biased-rrtstar and no budget) with an empty numba cache, that is the first run
after an install, which compiles, against later runs, which load the cache.

A planner name may carry parameter overrides: `biased-rrtstar+informed`,
`biased-rrtstar+delay_rewire=true+range=0.8` (values are JSON literals).

Prints per planner the median time to first solution and the median best length at 0.1, 0.5
and 1.0 s (over legs x seeds), then the same figures as ratios to `ompl-rrtstar` measured in
this process (median over legs x seeds of the per-run ratio; < 1 means ours is faster/shorter).
A run that has no solution yet at a checkpoint counts as infinitely long there.
The machine is shared and timings are noisy: compare ratios, not absolute times.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from experiments.perf.planner_targets import planner_spec

CHECKPOINTS = (0.1, 0.5, 1.0)
DEFAULT_PLANNERS = (
    "biased-rrtstar",
    "biased-rrtstar+informed",
    "ompl-rrtstar",
    "ompl-informedrrtstar",
    "ompl-bitstar",
    "ompl-rrtconnect",
)
BASELINE = "ompl-rrtstar"

_FIRST_RACE = """
import time
t, c = time.perf_counter(), time.process_time()
from experiments.tracks import load_track
from experiments.tracks.validate import planned_track
from planners.race import plan_race
plan_race(planned_track(load_track("forest")), "biased-rrtstar", seed=0)
print(time.perf_counter() - t, time.process_time() - c)
"""


def best_at(progress, t: float) -> float:
    """Best cost reached by time t (inf before the first solution)."""
    best = math.inf
    for time_s, _, cost in progress:
        if time_s <= t:
            best = min(best, cost)
    return best


def run(track_path: str, planners: list[str], time_limit: float, seeds: int) -> dict:
    from collision import World
    from experiments.tracks import load_track
    from planners.legs import race_legs
    from planners.problem import Budget
    from planners.race import leg_problem
    from planners.registry import get_planner, resolve_params

    track = load_track(track_path)
    world = World.from_track(track)
    legs = race_legs(track)
    budget = Budget(time_limit=time_limit)
    rows: dict[str, list[dict]] = {}
    for name in planners:
        base, extra = planner_spec(name)
        spec = get_planner(base)
        params = resolve_params(spec, extra)
        rows[name] = []
        for seed in range(seeds):
            for leg in legs:
                res = spec.solve(leg_problem(leg, world, budget, seed), params)
                rows[name].append(
                    {
                        "leg": leg.index,
                        "seed": seed,
                        "first": res.first_solution_s if res.solved else math.inf,
                        "iterations": res.iterations,
                        "it_first": res.progress[0][1] if res.solved and res.progress else math.inf,
                        **{f"best@{t}": best_at(res.progress, t) for t in CHECKPOINTS},
                        "final": res.length if res.solved else math.inf,
                        "it/s": res.iterations / res.time_s if res.time_s > 0 else math.nan,
                    }
                )
        print(f"  ran {name}", file=sys.stderr, flush=True)
    return {"track": track.name, "legs": len(legs), "rows": rows}


def _median(xs) -> float:
    return float(np.median(np.asarray(list(xs), dtype=float))) if xs else math.nan


def report(result: dict, time_limit: float, seeds: int) -> str:
    rows = result["rows"]
    w = max(26, *(len(name) + 1 for name in rows))  # planner column
    keys = ["first"] + [f"best@{t}" for t in CHECKPOINTS if t <= time_limit + 1e-9]
    out = [
        f"track {result['track']}: {result['legs']} legs x {seeds} seeds, {time_limit:g} s per leg"
    ]
    head = (
        f"{'planner':{w}s} {'iter/leg':>9s} {'it/s':>9s} {'it@first':>9s} {'first [s]':>10s}"
    ) + "".join(f" {k.replace('best@', 'len@') + ' [m]':>12s}" for k in keys[1:])
    out += ["", "medians over legs x seeds", head]
    for name, rs in rows.items():
        line = f"{name:{w}s} {_median(r['iterations'] for r in rs):9.0f} "
        line += f"{_median(r['it/s'] for r in rs):9.0f} "
        line += f"{_median(r['it_first'] for r in rs):9.0f} "
        line += f"{_median(r['first'] for r in rs):10.4f}"
        line += "".join(f" {_median(r[k] for r in rs):12.4f}" for k in keys[1:])
        out.append(line)
    if BASELINE in rows:
        base = {(r["leg"], r["seed"]): r for r in rows[BASELINE]}
        out += [
            "",
            f"ratios to {BASELINE} (median of per-run ratios; < 1 is better)",
            f"{'planner':{w}s} {'first':>10s}" + "".join(f" {k:>12s}" for k in keys[1:]),
        ]
        for name, rs in rows.items():
            if name == BASELINE:
                continue
            line = f"{name:{w}s}"
            for k in keys:
                ratios = []
                for r in rs:
                    b = base[(r["leg"], r["seed"])][k]
                    if math.isfinite(b) and b > 0:
                        ratios.append(r[k] / b)
                width = 10 if k == "first" else 12
                line += f" {_median(ratios):{width}.4f}"
            out.append(line)
        out += ["", "ratio of medians (ours / " + BASELINE + ")"]
        for name, rs in rows.items():
            if name == BASELINE:
                continue
            parts = []
            for k in keys:
                b = _median(r[k] for r in rows[BASELINE])
                parts.append(f"{k} {(_median(r[k] for r in rs) / b) if b else math.nan:.4f}")
            out.append(f"{name:{w}s} " + ", ".join(parts))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    from experiments.tracks import default_track_path
    from planners.registry import available_planner_names

    ap = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.planners",
        description=__doc__.splitlines()[0],
    )
    ap.add_argument("--track", default=None, help="track file (default: the embedded course)")
    ap.add_argument("--time", type=float, default=1.0, help="wall-time budget per leg [s]")
    ap.add_argument("--seeds", type=int, default=3, help="seeds per leg")
    ap.add_argument(
        "--targets",
        action="store_true",
        help="print issue 9's planner targets instead (see the module docstring)",
    )
    ap.add_argument("--race-seeds", type=int, default=10, help="--targets: seeds of the race")
    ap.add_argument(
        "--reference-time",
        type=float,
        default=3.0,
        help="--targets: seconds per leg of the reference planners",
    )
    ap.add_argument(
        "--planners",
        default=",".join(DEFAULT_PLANNERS),
        help="comma-separated names, or 'all'; '+informed' or '+key=value' after a "
        "name overrides its parameters (e.g. biased-rrtstar+delay_rewire=true)",
    )
    ap.add_argument(
        "--compile",
        action="store_true",
        help="print the first race's cost in a fresh process, cold and cached",
    )
    args = ap.parse_args(argv)
    if args.compile:
        from experiments.perf.collision import first_use, first_use_line

        cold, warm = first_use(_FIRST_RACE)
        print("First race (fresh process: import, forest, plan_race biased-rrtstar, no budget):")
        print(first_use_line(cold, warm, "the whole compiled planner and kernel"))
        return 0
    if args.targets:
        from experiments.perf.planner_targets import targets

        print(targets(args.seeds, args.race_seeds, args.reference_time))
        return 0
    if args.planners == "all":
        planners = available_planner_names() + ["biased-rrtstar+informed"]
    else:
        planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    if BASELINE not in planners:
        planners.append(BASELINE)
    result = run(args.track or default_track_path(), planners, args.time, args.seeds)
    print(report(result, args.time, args.seeds))
    return 0


if __name__ == "__main__":
    sys.exit(main())
