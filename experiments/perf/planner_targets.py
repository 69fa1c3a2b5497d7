"""Issue 9's planner targets, measured in one process (`python -m experiments.perf.planners
--targets`; the machine is shared, so every comparison is against a baseline run here, in turn
with the new code on the same legs).

- Speed: microseconds per iteration and iterations per second on forest's blocked legs at
  2,000 iterations per leg: ours (compiled) and OMPL's planners on the same checker, in turn,
  each as a ratio against OMPL RRT* (the baseline, measured here).
- First solution: median time to the first solution over legs x seeds on every shipped track,
  ours against OMPL RRTConnect (both on the new checker).
- Race: the whole forest race with no budget (our convergence rule), median over seeds of the
  sum of the legs' `time_s` and of the race length, against the reference: per leg the
  shortest path BIT*, Informed RRT* (and ours, informed) reach with `reference_time` seconds
  per leg and simplify, over two seeds, joined through the same gate segments.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

SPEED_ITERATIONS = 2000
SPEED_OMPL = ("ompl-rrtstar", "ompl-informedrrtstar", "ompl-bitstar", "ompl-rrtconnect")
REFERENCE = ("ompl-bitstar", "ompl-informedrrtstar", "biased-rrtstar+informed")
REFERENCE_SEEDS = 2
BASELINE = "ompl-rrtstar"  # the speed ratios' baseline


def planner_spec(name: str) -> tuple[str, dict]:
    """'base+informed+key=value...': a registered planner with parameter overrides ('informed'
    alone means informed = true; values are JSON literals, e.g. delay_rewire=true)."""
    base, *extras = name.split("+")
    params: dict = {}
    for extra in extras:
        key, sep, value = extra.partition("=")
        params[key] = json.loads(value) if sep else True
    return base, params


def _median(xs) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return float(np.median(xs)) if xs else math.nan


def _track(name: str) -> str:
    from experiments.tracks import shipped_tracks

    return next(p for p in shipped_tracks() if p.endswith(f"/{name}.toml"))


def _solvers():
    """name -> (solve, params, leg_problem, Budget)."""
    from planners.problem import Budget
    from planners.race import leg_problem
    from planners.registry import get_planner, resolve_params

    out = {}
    for name in ("biased-rrtstar", *SPEED_OMPL):
        spec = get_planner(name)
        out[name] = (spec.solve, resolve_params(spec, {}), leg_problem, Budget)
    return out


def speed(seeds: int) -> list[str]:
    from collision.world import World
    from experiments.tracks import load_track
    from planners.legs import race_legs

    track = load_track(_track("forest"))
    world, solvers = World.from_track(track), _solvers()
    legs = [leg for leg in race_legs(track) if world.segment_collides(leg.start, leg.goal)]
    per: dict[tuple[str, str], list[float]] = {}
    for seed in range(seeds):
        for leg in legs:
            for name in ("biased-rrtstar", *SPEED_OMPL):  # in turn: the same noise
                solve, params, leg_problem, budget = solvers[name]
                problem = leg_problem(leg, world, budget(iterations=SPEED_ITERATIONS), seed)
                c0 = time.process_time()
                res = solve(problem, params)
                cpu = time.process_time() - c0
                per.setdefault((name, "wall"), []).append(res.time_s / res.iterations)
                per.setdefault((name, "cpu"), []).append(cpu / res.iterations)
    base = _median(per[(BASELINE, "wall")])
    out = [
        f"speed: forest, {len(legs)} blocked legs x {seeds} seeds, {SPEED_ITERATIONS} "
        "iterations per leg (medians)",
        "wall time (time_s) and, in brackets, CPU time (process_time: what the code costs "
        "on a shared machine)",
        f"{'planner':24s} {'us/it':>16s} {'it/s':>9s} {'it/s x ' + BASELINE:>22s}",
    ]
    for name in ("biased-rrtstar", *SPEED_OMPL):
        wall, cpu = _median(per[(name, "wall")]), _median(per[(name, "cpu")])
        out.append(
            f"{name:24s} {wall * 1e6:7.2f} [{cpu * 1e6:6.2f}] {1 / wall:9.0f} {base / wall:22.2f}"
        )
    ours = _median(per[("biased-rrtstar", "wall")]) * 1e6
    ours_c = _median(per[("biased-rrtstar", "cpu")]) * 1e6
    out.append(
        f"TARGET ours <= 5 us per iteration on forest at {SPEED_ITERATIONS} iterations: "
        f"{ours:.2f} us wall, {ours_c:.2f} us CPU -> "
        f"{'met' if ours <= 5 else 'met in CPU time' if ours_c <= 5 else 'NOT met'}"
    )
    return out


def first_solution(seeds: int) -> list[str]:
    from collision.world import World
    from experiments.tracks import load_track, shipped_tracks
    from planners.legs import race_legs

    solvers = _solvers()
    out = [
        f"first solution: every shipped track, all legs x {seeds} seeds (medians, ms)",
        f"{'track':24s} {'ours':>9s} {'rrtconnect':>11s} {'ratio':>7s}",
    ]
    worst = 0.0
    for path in shipped_tracks():
        track = load_track(path)
        world = World.from_track(track)
        firsts: dict[str, list[float]] = {"biased-rrtstar": [], "ompl-rrtconnect": []}
        for seed in range(seeds):
            for leg in race_legs(track):
                for name, times in firsts.items():
                    solve, params, leg_problem, budget = solvers[name]
                    res = solve(
                        leg_problem(leg, world, budget(iterations=SPEED_ITERATIONS), seed), params
                    )
                    times.append(res.first_solution_s if res.solved else math.inf)
        ours, theirs = _median(firsts["biased-rrtstar"]), _median(firsts["ompl-rrtconnect"])
        worst = max(worst, ours / theirs)
        out.append(f"{track.name:24s} {ours * 1e3:9.3f} {theirs * 1e3:11.3f} {ours / theirs:7.3f}")
    out.append(
        f"TARGET first solution <= 0.2x OMPL RRTConnect's on every track: worst "
        f"{worst:.3f} -> {'met' if worst <= 0.2 else 'NOT met'}"
    )
    return out


def race(race_seeds: int, reference_time: float) -> list[str]:
    from collision.world import World
    from experiments.tracks import load_track
    from planners.problem import Budget
    from planners.race import leg_problem, plan_race
    from planners.registry import get_planner, resolve_params

    track = load_track(_track("forest"))
    world = World.from_track(track)
    plan_race(track, budget=Budget(), world=world)  # loads the compiled code
    totals, lengths, legs_only, cpus = [], [], [], []
    for seed in range(race_seeds):
        c0 = time.process_time()
        plan = plan_race(track, seed=seed, budget=Budget(), world=world)
        cpus.append(time.process_time() - c0)
        assert plan.solved, plan.failure
        totals.append(sum(r.time_s for r in plan.results))
        lengths.append(plan.length)
        legs_only.append(sum(r.length for r in plan.results))
    gates = lengths[0] - legs_only[0]  # the gate segments, the same in every plan
    best: dict[int, float] = {}
    who: dict[int, str] = {}
    for label in REFERENCE:
        base, extra = planner_spec(label)
        spec = get_planner(base)
        params = resolve_params(spec, {**extra, "simplify": True})
        for seed in range(REFERENCE_SEEDS):
            for leg in plan.legs:
                res = spec.solve(
                    leg_problem(leg, world, Budget(time_limit=reference_time), seed), params
                )
                if res.solved and res.length < best.get(leg.index, math.inf):
                    best[leg.index], who[leg.index] = res.length, label
    ref_legs = sum(best.values())
    ref = ref_legs + gates
    total_ms, length = _median(totals) * 1e3, _median(lengths)
    excess = length / ref - 1.0
    return [
        f"race: forest, no budget (convergence rule), median over {race_seeds} seeds",
        f"  planning time (sum of legs' time_s): {total_ms:.2f} ms "
        f"[{min(totals) * 1e3:.2f} .. {max(totals) * 1e3:.2f}]; CPU time of the whole "
        f"plan_race call {_median(cpus) * 1e3:.2f} ms",
        f"  race length {length:.3f} m (legs only {_median(legs_only):.3f} m)",
        f"  reference: {ref:.3f} m (legs only {ref_legs:.3f} m), the shortest leg of "
        f"{', '.join(REFERENCE)} at {reference_time:g} s per leg + simplify, "
        f"{REFERENCE_SEEDS} seeds (best per leg: {', '.join(who[i] for i in sorted(who))})",
        f"TARGET total planning time <= 10 ms: {total_ms:.2f} ms -> "
        f"{'met' if total_ms <= 10 else 'met in CPU time' if _median(cpus) <= 0.01 else 'NOT met'}",
        f"TARGET race length within 2% of the reference: {100 * excess:+.2f}% -> "
        f"{'met' if excess <= 0.02 else 'NOT met'}",
    ]


def targets(seeds: int, race_seeds: int, reference_time: float) -> str:
    lines = [f"planner targets (ratios against {BASELINE} and the reference, measured here)"]
    for part in (speed(seeds), first_solution(seeds), race(race_seeds, reference_time)):
        lines += ["", *part]
    return "\n".join(lines)
