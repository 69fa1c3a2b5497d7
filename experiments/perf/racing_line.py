"""Racing line benchmark: the flown lap of the racing line against the spline and the point mass.

    python -m experiments.perf.racing_line [--tracks NAME ...] [--limits V/A ...] [--out CSV]

For every shipped track (one plan each: biased RRT*, seed 0, 2000 iterations per leg) and every
(v_max, a_max): the point-mass optimum under the same limits (the lower bound, same gates and
parts, the plan's homotopy), our spline trajectory flown, the racing line flown (jerk, thrust and
lean limits of the Crazyflie model), the ratio racing-line lap / point-mass lap, whether both
flights succeeded, and the optimiser's solve time (wall, and CPU time of this process: the
machine may be shared). Laps are the flight's clock: leaving the takeoff hover to crossing the
last gate; the point-mass lap is the same span. Figures are simulated seconds except the solve
times. Target (issue 12): racing-line flown lap <= 1.15x the point-mass optimum at (4, 8).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import pandas as pd

from collision.world import World
from experiments.flight import FlightSettings, fly_trajectory, racing_options
from experiments.tracks import load_track, shipped_tracks
from planners.errors import PlanningError
from planners.problem import Budget
from planners.race import plan_race
from planners.racing_line import racing_trajectory
from planners.trajectory import build_trajectory

LIMITS = [(2.0, 4.0), (4.0, 8.0), (6.0, 12.0)]
TARGET = 1.15


def _lap(result) -> float:
    return result.lap_time_s if result.lap_time_s is not None else math.nan


def bench_row(track, plan, world, v_max: float, a_max: float, settings: FlightSettings) -> dict:
    spline = build_trajectory(plan, world, v_max=v_max, a_max=a_max)
    flown_spline = fly_trajectory(spline, track, settings)
    row = {
        "track": track.name,
        "v_max": v_max,
        "a_max": a_max,
        "spline_lap_s": _lap(flown_spline),
        "spline_ok": flown_spline.success,
    }
    try:
        line, info = racing_trajectory(
            plan, world, v_max, a_max, spline=spline, options=racing_options()
        )
    except PlanningError as e:
        return {**row, "failure": " ".join(e.lines)}
    flown = fly_trajectory(line, track, settings)
    pm = info.point_mass_lap_s if info.point_mass_lap_s is not None else math.nan
    return {
        **row,
        "point_mass_s": pm,
        "line_planned_s": line.lap_duration,
        "line_lap_s": _lap(flown),
        "ratio": _lap(flown) / pm,
        "line_ok": flown.success,
        "err_m": flown.max_tracking_error_m,
        "solve_s": info.solve_time_s,
        "solve_cpu_s": info.solve_cpu_s,
        "pm_cpu_s": info.point_mass_solve_cpu_s,
        "nodes": info.nodes,
        "iterations": info.iterations,
        "repairs": info.repairs,
        "failure": flown.failure or flown_spline.failure,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.racing_line",
        description=__doc__.splitlines()[0],
    )
    ap.add_argument("--tracks", nargs="*", help="track names (file stems; default: all shipped)")
    ap.add_argument("--limits", nargs="*", help="V/A pairs, e.g. 4/8 (default 2/4 4/8 6/12)")
    ap.add_argument("--planner", default="biased-rrtstar")
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="CSV file for the table")
    args = ap.parse_args(argv)
    limits = LIMITS
    if args.limits:
        try:
            limits = [tuple(float(x) for x in s.split("/")) for s in args.limits]
        except ValueError:
            print(f"--limits: expected V/A pairs like 4/8, got {args.limits}", file=sys.stderr)
            return 2
    paths = shipped_tracks()
    if args.tracks:
        paths = [p for p in paths if Path(p).stem in args.tracks]
        if not paths:
            print(f"--tracks: none of {args.tracks} is a shipped track", file=sys.stderr)
            return 2
    settings = FlightSettings()
    t_wall = time.perf_counter()
    rows = []
    for path in paths:
        track = load_track(path)
        world = World.from_track(track)
        plan = plan_race(
            track,
            args.planner,
            seed=args.seed,
            budget=Budget(iterations=args.iterations),
            world=world,
        )
        if not plan.solved:
            print(f"{track.name}: plan failed: {plan.failure}", file=sys.stderr)
            continue
        for v, a in limits:
            row = bench_row(track, plan, world, v, a, settings)
            rows.append(row)
            pm, line = row.get("point_mass_s", math.nan), row.get("line_lap_s", math.nan)
            print(
                f"  {track.name} {v:g}/{a:g}: point mass {pm:.3f} s, spline "
                f"{row['spline_lap_s']:.3f} s, line {line:.3f} s, ratio "
                f"{row.get('ratio', math.nan):.3f} {row.get('failure', '')}",
                flush=True,
            )
    df = pd.DataFrame(rows)
    cols = [
        c
        for c in (
            "track",
            "v_max",
            "a_max",
            "point_mass_s",
            "spline_lap_s",
            "line_planned_s",
            "line_lap_s",
            "ratio",
            "spline_ok",
            "line_ok",
            "err_m",
            "solve_s",
            "solve_cpu_s",
            "pm_cpu_s",
            "nodes",
            "iterations",
            "repairs",
        )
        if c in df
    ]
    with pd.option_context(
        "display.width", 220, "display.max_columns", 30, "display.float_format", "{:.3f}".format
    ):
        print(df[cols].to_string(index=False))
    at_target = df[(df.v_max == 4.0) & (df.a_max == 8.0)] if len(df) else df
    if len(at_target) and "ratio" in at_target:
        ok = bool((at_target.ratio <= TARGET).all() and at_target.line_ok.all())
        print(
            f"\ntarget at 4/8 (flown racing-line lap <= {TARGET}x point mass, every flight "
            f"succeeding): {'met' if ok else 'NOT met'}; worst ratio "
            f"{at_target.ratio.max():.3f}"
        )
    for r in rows:
        if r.get("failure"):
            print(f"  {r['track']} {r['v_max']:g}/{r['a_max']:g}: {r['failure']}")
    if args.out:
        out = Path(args.out)
        tmp = out.with_suffix(out.suffix + ".tmp")
        df.to_csv(tmp, index=False)
        tmp.replace(out)
        print(f"wrote {out}")
    print(f"(wall {time.perf_counter() - t_wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
