"""Racing line benchmark: the compiled line's CPU, its lap against the point-mass optimum, races.

    python -m experiments.perf.racing_line [--tracks NAME ...] [--limits V/A ...] [--no-optimum]
                                           [--laps-of TRACK] [--out CSV]

For every shipped track (one plan each: biased RRT*, seed 0, 2000 iterations per leg) and every
(v_max, a_max) (default 4/8), on the plan as planned (from the hover point):
- the spline, flown;
- the racing line (`--trajectory time-optimal`, the vehicle's thrust and lean limits), built as
  the pipeline builds it and flown: the trajectory stage's CPU (`time.process_time` of this
  process: the machine may be shared), what flew (the line, or the spline and why), the planned
  and flown lap;
- the point-mass optimum: the CasADi / IPOPT point-mass program solved from the refined line
  (`--refine`, itself flown too), the same margins and openings: the reference of the lap target
  (`line / opt`). Seconds on aer1217, about a minute on forest; `--no-optimum` skips it;
- the lap bound (`planners.motion.racing_refine.lap_bound`: the exact point-mass limits through
  the full openings, a relaxation, so below every feasible lap: `line / bound`).
Then the race as `gateplan race TRACK` flies it (from rest on the ground, `flown_plan`): the
spline's and the line's race time on lsy's clock (from the first control step on the ground to
the last gate).

A track no race can fly under "inflate" (its gates close under the cover: lsy-level2) is
planned and flown on its nominal world ("replan"'s), and says so. Then: the cost in gates
(`--laps-of`, default aer1217: the track's order repeated to 8, 16 and 32 gates, one plan each,
the line's CPU per gate), the line on every track planned with the race's default budget (what
`gateplan race TRACK --trajectory time-optimal` flies: made or fallen back, CPU, planned lap),
and the in-flight re-solve (`planners.replan.replan_rest` with `--trajectory time-optimal`
from 8 instants along the spline on the nominal world: the median CPU of the line's re-solve
of the remaining gates).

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
from experiments.pipeline import flown_plan
from experiments.tracks import load_track, shipped_tracks
from planners.errors import GateplanError
from planners.motion.racing_line import compile_kernels, racing_trajectory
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


def line_row(name, track, plan, world, v, a, settings, *, refine: bool, tag: str = "") -> dict:
    """One way of making the line, built and flown (`tag`: the columns' prefix)."""
    tag = tag or ("refine" if refine else "line")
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
    return flown_row(tag, traj, cpu, track, settings)


def flown_row(tag: str, traj, cpu: float, track, settings) -> dict:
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


def optimum_row(track, plan, world, v: float, a: float, spline, settings) -> dict:
    """The CasADi / IPOPT line (`--refine`, from the compiled line) flown, and the point-mass
    optimum it solves from it (the same margins and openings: the lap target's reference)."""
    try:
        (traj, info), cpu = _timed(
            lambda: racing_trajectory(plan, world, v, a, options=racing_options(),
                                      spline=spline, refine=True, point_mass=True)
        )  # fmt: skip
    except GateplanError as e:
        return {"refine_failure": " ".join(e.lines), "optimum_s": math.nan}
    row = flown_row("refine", traj, cpu, track, settings)
    row["optimum_s"] = _num(info.point_mass_lap_s)
    return row


def ground_rows(track, plan, world, v: float, a: float, settings) -> dict:
    """The race as `gateplan race` flies it: from rest on the ground (`flown_plan`), the
    spline and the line, each flown; lsy's race time."""
    ground = flown_plan(plan, world, settings)
    spline = build_trajectory(ground, world, TrajectorySettings(v_max=v, a_max=a))
    row = {"spline_race_s": _num(fly_trajectory(spline, track, settings).race_time_s)}
    line = line_row(track.name, track, ground, world, v, a, settings, refine=False, tag="ground")
    row["line_race_s"] = line.get("ground_race_s", math.nan)
    row["ground_made"] = line.get("ground_made", "-")
    row["ground_ok"] = line.get("ground_ok", False)
    if line.get("ground_fallback") or line.get("ground_failure"):
        row["ground_why"] = line.get("ground_fallback") or line.get("ground_failure")
    return row


def bench_row(track, plan, world, v: float, a: float, settings, optimum: bool) -> dict:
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
    }
    try:
        bound, bound_cpu = _timed(lambda: lap_bound(plan, world, v, a, spline=spline))
        row.update(bound_s=bound.lap, bound_cpu_s=bound_cpu)
    except GateplanError as e:
        row.update(bound_s=math.nan, bound_failure=" ".join(e.lines))
    row.update(line_row(track.name, track, plan, world, v, a, settings, refine=False))
    row["line_ratio"] = row.get("line_lap_s", math.nan) / row["bound_s"]
    row["optimum_s"] = math.nan
    if optimum:
        row.update(optimum_row(track, plan, world, v, a, spline, settings))
        row["refine_ratio"] = row.get("refine_lap_s", math.nan) / row["optimum_s"]
    row["line_opt_ratio"] = row.get("line_lap_s", math.nan) / row["optimum_s"]
    row.update(ground_rows(track, plan, world, v, a, settings))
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
    ap.add_argument(
        "--no-optimum",
        action="store_true",
        help="skip the CasADi line (--refine) and its point-mass optimum (minutes on forest)",
    )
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
            row = bench_row(track, plan, world, v, a, settings, not args.no_optimum)
            rows.append(row)
            print(
                f"  {track.name} {v:g}/{a:g}: line {row.get('line_cpu_s', math.nan):.3f} s CPU "
                f"({row.get('line_made', '-')}), lap {row.get('line_lap_s', math.nan):.3f} s, "
                f"optimum {row['optimum_s']:.3f} s (x{row['line_opt_ratio']:.3f}), bound "
                f"{row['bound_s']:.3f} s (x{row['line_ratio']:.3f}), race from the ground "
                f"{row.get('line_race_s', math.nan):.3f} s ({row.get('ground_made', '-')}) "
                f"{row.get('line_fallback', '')}",
                flush=True,
            )
    df = pd.DataFrame(rows)
    cols = [
        c
        for c in (
            "track",
            "v_max",
            "a_max",
            "line_cpu_s",
            "line_made",
            "spline_lap_s",
            "line_planned_s",
            "line_lap_s",
            "optimum_s",
            "line_opt_ratio",
            "bound_s",
            "line_ratio",
            "refine_lap_s",
            "refine_ratio",
            "refine_cpu_s",
            "spline_race_s",
            "line_race_s",
            "ground_made",
            "line_ok",
            "ground_ok",
            "bound_cpu_s",
        )  # fmt: skip
        if c in df
    ]
    with pd.option_context(
        "display.width", 250, "display.max_columns", 30, "display.float_format", "{:.3f}".format
    ):
        print(df[cols].to_string(index=False))
    print("(CPU seconds: time.process_time of this process; laps and race times: simulated s)")
    print("(line / opt: flown lap over the point-mass optimum; line / bound: over the lap bound)")
    for r in rows:
        for tag in ("line", "refine"):
            if r.get(f"{tag}_fallback"):
                print(f"  {r['track']} {tag}: fell back to the spline: {r[f'{tag}_fallback']}")
        if r.get("ground_why"):
            print(f"  {r['track']} from the ground: {r['ground_why']}")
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
