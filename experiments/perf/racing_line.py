"""Racing line benchmark: the compiled line's CPU time, its lap against the lap bound, race time.

    python -m experiments.perf.racing_line [--tracks NAME ...] [--limits V/A ...] [--before]
                                           [--laps-of TRACK] [--out CSV]

For every shipped track (one plan each: biased RRT*, seed 0, 2000 iterations per leg) and every
(v_max, a_max) (default 4/8): the spline flown; the racing line (`--trajectory time-optimal`,
the vehicle's thrust and lean limits) built as the pipeline builds it and flown; and the lap
bound (`planners.motion.racing_refine.lap_bound`: the exact point-mass limits through the full
openings, a relaxation, so below every feasible lap). Printed per track: the trajectory stage's
CPU time (spline + line, `time.process_time` of this process: the machine may be shared), what
flew (the line, or the spline it fell back to and why), the planned and flown lap, lap / bound,
and the race time (lsy's clock: from the first control step on the ground to the last gate).

A track no race can fly under "inflate" (its gates close under the cover: lsy-level2) is
planned and flown on its nominal world ("replan"'s), and says so. Then: the cost in gates
(`--laps-of`, default aer1217: the track's order repeated to 8, 16 and 32 gates, one plan each,
the line's CPU per gate), the line on every track planned with the race's default budget (what
`gateplan race TRACK --trajectory time-optimal` flies: made or fallen back, CPU, planned lap),
and the in-flight re-solve (`planners.replan.replan_rest` with `--trajectory time-optimal`
from 8 instants along the spline on the nominal world: the median CPU of the line's re-solve
of the remaining gates).

`--before` also builds and flies the CasADi / IPOPT line (`--refine`, the offline reference,
seconds to minutes of CPU per track) in the same process: the before/after of issue 20.
Targets (issue 20, idle machine, 4/8): trajectory stage <= 1 s CPU on forest-like tracks and
<= 0.2 s on aer1217; flown lap <= 1.05x the point-mass optimum; 32 gates <= 2 s; re-solve in
flight <= 50 ms median.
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
from experiments.flight import fly_trajectory, racing_options
from experiments.flight.settings import FlightSettings
from experiments.tracks import load_track, shipped_tracks
from planners.errors import GateplanError
from planners.motion.racing_line import compile_kernels
from planners.motion.racing_refine import lap_bound
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race
from planners.settings import PlanSettings

LIMITS = [(4.0, 8.0)]


def _num(x) -> float:
    return float(x) if x is not None else math.nan


def _timed(fn):
    c0 = time.process_time()
    out = fn()
    return out, time.process_time() - c0


def line_row(name, track, plan, world, v, a, settings, *, refine: bool) -> dict:
    """One way of making the line, built and flown."""
    tag = "refine" if refine else "line"
    try:
        traj, cpu = _timed(
            lambda: build_trajectory(
                plan,
                world,
                TrajectorySettings(v_max=v, a_max=a, method="time-optimal", refine=refine),
                racing=racing_options(),
            )
        )
    except GateplanError as e:
        return {f"{tag}_failure": " ".join(e.lines)}
    flown = fly_trajectory(traj, track, settings)
    info = traj.info or {}
    return {
        f"{tag}_cpu_s": cpu,
        f"{tag}_made": traj.method,
        f"{tag}_fallback": info.get("fallback") or "",
        f"{tag}_planned_s": traj.lap_duration,
        f"{tag}_lap_s": _num(flown.lap_time_s),
        f"{tag}_race_s": _num(flown.race_time_s),
        f"{tag}_ok": flown.success,
        f"{tag}_failure": flown.failure,
    }


def bench_row(track, plan, world, v: float, a: float, settings, before: bool) -> dict:
    spline, spline_cpu = _timed(
        lambda: build_trajectory(plan, world, TrajectorySettings(v_max=v, a_max=a))
    )
    flown = fly_trajectory(spline, track, settings)
    row = {
        "track": track.name,
        "v_max": v,
        "a_max": a,
        "spline_cpu_s": spline_cpu,
        "spline_lap_s": _num(flown.lap_time_s),
        "spline_race_s": _num(flown.race_time_s),
    }
    try:
        bound, bound_cpu = _timed(lambda: lap_bound(plan, world, v, a, spline=spline))
        row.update(bound_s=bound.lap, bound_cpu_s=bound_cpu)
    except GateplanError as e:
        row.update(bound_s=math.nan, bound_failure=" ".join(e.lines))
    row.update(line_row(track.name, track, plan, world, v, a, settings, refine=False))
    row["line_ratio"] = row.get("line_lap_s", math.nan) / row["bound_s"]
    if before:
        row.update(line_row(track.name, track, plan, world, v, a, settings, refine=True))
        row["refine_ratio"] = row.get("refine_lap_s", math.nan) / row["bound_s"]
    return row


def _plan(track, world, args):
    return plan_race(
        track, args.planner, seed=args.seed, budget=Budget(iterations=args.iterations),
        world=world,
    )  # fmt: skip


def scaling_rows(track, args, v: float, a: float) -> list[dict]:
    """The line's CPU on the track's order repeated to 8, 16 and 32 gates."""
    from dataclasses import replace

    rows = []
    for n in (8, 16, 32):
        order = tuple((list(track.order) * (n // len(track.order) + 1))[:n])
        long = replace(track, order=order, name=f"{track.name} x{n}")
        world = World.from_track(long)
        plan = _plan(long, world, args)
        if not plan.solved:
            rows.append({"gates": n, "failure": plan.failure})
            continue
        spline = build_trajectory(plan, world, TrajectorySettings(v_max=v, a_max=a))
        racing = racing_options()
        c0 = time.process_time()
        line = TrajectorySettings(v_max=v, a_max=a, method="time-optimal")
        traj = build_trajectory(plan, world, line, racing=racing)
        cpu = time.process_time() - c0
        rows.append({"gates": n, "line_cpu_s": cpu, "made": traj.method,
                     "lap_s": traj.lap_duration, "spline_lap_s": spline.lap_duration,
                     "fallback": (traj.info or {}).get("fallback", "")})  # fmt: skip
    return rows


def default_budget_rows(paths, v: float, a: float) -> list[dict]:
    """The line on every shipped track planned with the race's default budget (the planner's
    own stopping rule: what `gateplan race TRACK --trajectory time-optimal` flies), not flown."""
    from experiments.tracks.validate import validate_track

    rows = []
    for path in paths:
        track = load_track(path)
        if validate_track(track, PlanSettings().approach, "inflate"):
            track = track.nominal()
        world = World.from_track(track)
        plan = plan_race(track, world=world)
        if not plan.solved:
            rows.append({"track": track.name, "failure": plan.failure})
            continue
        line = TrajectorySettings(v_max=v, a_max=a, method="time-optimal")
        c0 = time.process_time()
        traj = build_trajectory(plan, world, line, racing=racing_options())
        cpu = time.process_time() - c0
        rows.append({"track": track.name, "line_cpu_s": cpu, "made": traj.method,
                     "planned_s": traj.lap_duration,
                     "fallback": (traj.info or {}).get("fallback", "")})  # fmt: skip
    return rows


def resolve_row(track, args, v: float, a: float) -> dict:
    """The in-flight re-solve: `replan_rest` with the line from 8 instants along the spline
    (nominal world, the replan policy's), the CPU of each line re-solve (its record's)."""
    from planners.replan import replan_rest

    known = track.nominal()
    world = World.from_track(known)
    plan = _plan(known, world, args)
    if not plan.solved:
        return {"failure": plan.failure}
    spline = build_trajectory(plan, world, TrajectorySettings(v_max=v, a_max=a))
    limits = TrajectorySettings(method="time-optimal", v_max=v, a_max=a)
    ps = PlanSettings(planner=args.planner, seed=args.seed, iterations=args.iterations)
    gates = np.asarray(spline.gate_times)
    cpus, fallbacks = [], []
    for k, t in enumerate(np.linspace(0.1, 0.8, 8) * spline.lap_duration):
        nxt = int(np.searchsorted(gates, t + 0.05))
        res = replan_rest(known, world, ps, limits, spline, float(t), nxt, k,
                          racing=racing_options())  # fmt: skip
        if res.trajectory is None:
            continue
        if res.line_fallback:
            fallbacks.append(res.line_fallback)
        elif res.trajectory.info:
            cpus.append(res.trajectory.info["solve_cpu_s"])
    return {
        "solves": len(cpus),
        "fallbacks": len(fallbacks),
        "median_cpu_s": float(np.median(cpus)) if cpus else math.nan,
        "max_cpu_s": float(np.max(cpus)) if cpus else math.nan,
        "why": fallbacks[:1],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.racing_line",
        description=__doc__.splitlines()[0],
    )
    ap.add_argument("--tracks", nargs="*", help="track names (file stems; default: all shipped)")
    ap.add_argument("--limits", nargs="*", help="V/A pairs, e.g. 4/8 (default 4/8)")
    ap.add_argument("--planner", default="biased-rrtstar")
    ap.add_argument("--iterations", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--before", action="store_true", help="also the CasADi line (--refine)")
    ap.add_argument("--laps-of", default="aer1217", help="track repeated to 8-32 gates ('': none)")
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
    from experiments.tracks.validate import validate_track

    settings = FlightSettings()
    compile_kernels()  # once per process: the compile (or cache load) is not the line's
    rows = []
    for path in paths:
        track = load_track(path)
        if validate_track(track, PlanSettings().approach, "inflate"):
            print(f"  {track.name}: its gates close under 'inflate': planned on its nominal world")
            track = track.nominal()
        world = World.from_track(track)
        plan = _plan(track, world, args)
        if not plan.solved:
            print(f"{track.name}: plan failed: {plan.failure}", file=sys.stderr)
            continue
        for v, a in limits:
            row = bench_row(track, plan, world, v, a, settings, args.before)
            rows.append(row)
            print(
                f"  {track.name} {v:g}/{a:g}: line {row.get('line_cpu_s', math.nan):.3f} s CPU "
                f"({row.get('line_made', '-')}), lap {row.get('line_lap_s', math.nan):.3f} s, "
                f"bound {row['bound_s']:.3f} s, ratio {row['line_ratio']:.3f}, race "
                f"{row.get('line_race_s', math.nan):.3f} s {row.get('line_fallback', '')}",
                flush=True,
            )
    df = pd.DataFrame(rows)
    cols = [
        c
        for c in (
            "track",
            "v_max",
            "a_max",
            "bound_s",
            "spline_lap_s",
            "line_cpu_s",
            "line_made",
            "line_planned_s",
            "line_lap_s",
            "line_ratio",
            "line_race_s",
            "line_ok",
            "refine_cpu_s",
            "refine_lap_s",
            "refine_ratio",
            "refine_race_s",
            "refine_ok",
            "spline_race_s",
            "bound_cpu_s",
        )  # fmt: skip
        if c in df
    ]
    with pd.option_context(
        "display.width", 250, "display.max_columns", 30, "display.float_format", "{:.3f}".format
    ):
        print(df[cols].to_string(index=False))
    print("(CPU seconds: time.process_time of this process; laps and race times: simulated s)")
    for r in rows:
        for tag in ("line", "refine"):
            if r.get(f"{tag}_fallback"):
                print(f"  {r['track']} {tag}: fell back to the spline: {r[f'{tag}_fallback']}")
    v, a = limits[0]
    print(f"with the race's default planner budget (the planner's own stopping rule, {v:g}/{a:g}):")
    print(pd.DataFrame(default_budget_rows(paths, v, a)).to_string(index=False))
    if args.laps_of:
        base = load_track(args.laps_of)
        scaling = pd.DataFrame(scaling_rows(base, args, v, a))
        if "line_cpu_s" in scaling:
            scaling["cpu_per_gate_ms"] = 1e3 * scaling["line_cpu_s"] / scaling["gates"]
        print(f"cost in gates ({base.name}'s order repeated, {v:g}/{a:g}):")
        print(scaling.to_string(index=False))
        r = resolve_row(base, args, v, a)
        print(f"in-flight re-solve ({base.name}, nominal world, 8 instants): {r}")
    if args.out:
        out = Path(args.out)
        tmp = out.with_suffix(out.suffix + ".tmp")
        df.to_csv(tmp, index=False)
        tmp.replace(out)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
