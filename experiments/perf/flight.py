"""Flight benchmark: time-optimal scaling against the seed's fixed gain, and the fastest limits.

    python -m experiments.perf.flight [--out DIR] [--planner NAME] [--iterations K] [--quick]

1. Default track, one plan: for several (v_max, a_max) the time-optimal trajectory is flown;
   for several gains the seed's fixed scaling is flown. Each row gives the planned and flown
   lap (takeoff hover -> last gate), the ratio flown lap / time-optimal lap of the same path
   under the same limits (for a gain row: the limits that trajectory actually reaches, its peak
   speed and acceleration), tracking error, the worst gate-crossing offset from the centre,
   the fraction of tracking steps with a saturated rotor, success and why not.
2. Every shipped track, one plan each: a ladder of limits flown until it fails; the fastest
   rung that succeeds on every track, and what went wrong above it.
Figures are simulated seconds (deterministic), not wall time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from collision.world import World
from experiments.flight import fly_trajectory
from experiments.flight.settings import FlightSettings
from experiments.tracks import default_track_path, load_track, shipped_tracks
from planners.motion.settings import TrajectorySettings
from planners.motion.timescale import peak_acceleration
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race

OPTIMAL = [
    (1.0, 2.0),
    (2.0, 4.0),
    (3.0, 6.0),
    (4.0, 8.0),
    (5.0, 10.0),
    (6.0, 12.0),
    (6.0, 15.0),
    (8.0, 18.0),
    (8.0, 21.0),
]
GAINS = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0]
LADDER = [(2.0, 4.0), (3.0, 6.0), (4.0, 8.0), (5.0, 10.0), (6.0, 12.0), (6.0, 15.0), (8.0, 18.0)]


def _row(track, plan, world, scaling, v_max, a_max, gain, settings) -> dict:
    limits = TrajectorySettings(v_max=v_max, a_max=a_max, scaling=scaling, gain=gain)
    traj = build_trajectory(plan, world, limits)
    t = np.linspace(0.0, traj.duration, 4001)
    peak_v = float(np.linalg.norm(traj.states(t)[1], axis=1).max())
    peak_a = peak_acceleration(traj.curve, traj.time_map)
    if scaling == "optimal":
        reference = traj.lap_duration
    else:  # the time-optimal lap under the limits this gain trajectory itself reaches
        peak = TrajectorySettings(v_max=peak_v, a_max=peak_a)
        reference = build_trajectory(plan, world, peak).lap_duration
    r = fly_trajectory(traj, track, settings)
    lap = r.lap_time_s
    return {
        "track": track.name,
        "scaling": scaling,
        "v_max": v_max if scaling == "optimal" else math.nan,
        "a_max": a_max if scaling == "optimal" else math.nan,
        "gain": gain if scaling == "gain" else math.nan,
        "peak_v": peak_v,
        "peak_a": peak_a,
        "planned_lap_s": traj.lap_duration,
        "optimal_lap_s": reference,
        "flown_lap_s": lap if lap is not None else math.nan,
        "lap_ratio": lap / reference if lap is not None else math.nan,
        "max_err_m": r.max_tracking_error_m,
        "mean_err_m": r.mean_tracking_error_m,
        "worst_gate_offset_m": max(r.gate_offsets_m) if r.gate_offsets_m else math.nan,
        "saturated": r.saturation_fraction,
        "success": r.success,
        "failure": r.failure,
    }


def _print(df: pd.DataFrame, cols: list[str]) -> None:
    with pd.option_context(
        "display.width", 200, "display.max_columns", 30, "display.float_format", "{:.3f}".format
    ):
        print(df[cols].to_string(index=False))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.flight",
        description=__doc__.splitlines()[0],
    )
    ap.add_argument("--planner", default="biased-rrtstar")
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="folder for default_track.csv and ladder.csv")
    ap.add_argument("--quick", action="store_true", help="fewer settings (a smoke run)")
    args = ap.parse_args(argv)
    settings = FlightSettings()
    budget = Budget(iterations=args.iterations)
    optimal, gains, ladder = (
        (OPTIMAL[:3], GAINS[:2], LADDER[:2]) if args.quick else (OPTIMAL, GAINS, LADDER)
    )
    t_wall = time.perf_counter()

    track = load_track(default_track_path())
    world = World.from_track(track)
    plan = plan_race(track, args.planner, seed=args.seed, budget=budget, world=world)
    if not plan.solved:
        print(f"plan failed: {plan.failure}", file=sys.stderr)
        return 3
    print(
        f"== default track {track.name}: {args.planner}, seed {args.seed}, "
        f"{args.iterations} iterations/leg, path {plan.length:.2f} m; "
        f"physics {settings.pyb_freq} Hz, control {settings.ctrl_freq} Hz =="
    )
    rows = [_row(track, plan, world, "optimal", v, a, 1.0, settings) for v, a in optimal]
    rows += [_row(track, plan, world, "gain", 2.0, 4.0, g, settings) for g in gains]
    df = pd.DataFrame(rows)
    _print(
        df,
        [
            "scaling",
            "v_max",
            "a_max",
            "gain",
            "peak_v",
            "peak_a",
            "planned_lap_s",
            "optimal_lap_s",
            "flown_lap_s",
            "lap_ratio",
            "max_err_m",
            "mean_err_m",
            "worst_gate_offset_m",
            "saturated",
            "success",
        ],
    )
    for r in rows:
        if not r["success"]:
            label = (
                f"v_max {r['v_max']:g}, a_max {r['a_max']:g}"
                if r["scaling"] == "optimal"
                else f"gain {r['gain']:g}"
            )
            print(f"  failed at {r['scaling']} {label}: {r['failure']}")

    print("\n== every shipped track: the ladder of limits (time-optimal scaling) ==")
    ladder_rows = []
    for path in shipped_tracks():
        tr = load_track(path)
        w = World.from_track(tr)
        pl = plan_race(tr, args.planner, seed=args.seed, budget=budget, world=w)
        if not pl.solved:
            print(f"  {tr.name}: plan failed: {pl.failure}")
            continue
        for v, a in ladder:
            r = _row(tr, pl, w, "optimal", v, a, 1.0, settings)
            ladder_rows.append(r)
            if not r["success"]:
                break  # higher rungs only get worse; the failure row says why
    lad = pd.DataFrame(ladder_rows)
    _print(
        lad,
        [
            "track",
            "v_max",
            "a_max",
            "planned_lap_s",
            "flown_lap_s",
            "lap_ratio",
            "max_err_m",
            "worst_gate_offset_m",
            "saturated",
            "success",
        ],
    )
    ok_all = []
    for v, a in ladder:
        sel = lad[(lad.v_max == v) & (lad.a_max == a)]
        if len(sel) == lad.track.nunique() and sel.success.all():
            ok_all.append((v, a))
    if ok_all:
        v, a = ok_all[-1]
        print(
            f"\nfastest rung that succeeds on every shipped track: v_max {v:g} m/s, "
            f"a_max {a:g} m/s^2"
        )
    for r in ladder_rows:
        if not r["success"]:
            print(
                f"  {r['track']} fails at v_max {r['v_max']:g}, a_max {r['a_max']:g}: "
                f"{r['failure']} (max tracking error {r['max_err_m']:.3f} m, worst gate "
                f"offset {r['worst_gate_offset_m']:.3f} m, saturated {r['saturated']:.0%})"
            )
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        df.to_csv(out / "default_track.csv", index=False)
        lad.to_csv(out / "ladder.csv", index=False)
        print(f"\nwrote {out / 'default_track.csv'} and {out / 'ladder.csv'}")
    print(f"(wall {time.perf_counter() - t_wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
