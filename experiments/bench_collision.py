"""How fast the collision checkers are: segments per second for each path, FCL as the baseline.

`python -m experiments.bench_collision` (or `gateplan bench-collision`) times, on the same
segments in the same process:
- the analytic batch path (`World.segments_collide`, N segments in one call),
- the analytic scalar path (`World.segment_collides`, one Python call per segment),
- planner-sized batches (1-64 segments to one shared end) on the small-batch routes (up to 8
  segments one scalar call each, then one NumPy pass), against the large-batch path forced on
  the same segments (the fixed cost per call is what matters there),
- `FclWorld.segments_collide` (python-fcl, the reference),
- the OMPL motion validator as OMPL calls it: `si.checkMotion(s1, s2)` from Python, and a real
  RRT* run whose validator calls are counted (per-call cost = solve time / calls, an upper bound
  since it includes the planner's own work).
Segments: starts uniform in the arena, directions uniform on the sphere, lengths uniform in
[0, max_length] (RRT-like steps by default); a second set with both endpoints uniform ("long").
Timings are the best of `repeats` runs; the machine may be shared, so the ratios (measured in
the same run) matter more than the absolute rates.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from collision import World
from collision.fcl_backend import FclWorld
from collision.track import Gate, GateType, Obstacle, Track
from experiments.tracks import default_track_path, load_track, shipped_tracks


@dataclass(frozen=True)
class Rate:
    track: str
    segments: str  # which segment set
    path: str  # which checker path
    n: int
    seconds: float  # best of the repeats, for n segments

    @property
    def per_second(self) -> float:
        return self.n / self.seconds

    @property
    def us_per_segment(self) -> float:
        return 1e6 * self.seconds / self.n


def segment_sets(world: World, n: int, max_length: float, seed: int) -> dict[str, tuple]:
    """The two segment sets: short random steps and long arena-wide segments."""
    rng = np.random.default_rng(seed)
    lo, hi = world.arena_low, world.arena_high
    p0 = rng.uniform(lo, hi, (n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p1 = np.clip(p0 + d * rng.uniform(0.0, max_length, (n, 1)), lo, hi)
    q0, q1 = rng.uniform(lo, hi, (n, 3)), rng.uniform(lo, hi, (n, 3))
    return {f"short (<= {max_length:g} m)": (p0, p1), "long (endpoints uniform)": (q0, q1)}


def _best(fn: Callable[[], object], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def forest_track() -> Track:
    """A shipped track with 16 poles and 6 gates, else one built here (the scalar target's)."""
    for path in shipped_tracks():
        t = load_track(path)
        if len(t.obstacles) == 16 and len(t.gates) == 6:
            return t
    base = load_track(default_track_path())
    tall = GateType(1.0, 0.40, 0.05, 0.05, 0.05)
    gates = tuple(
        Gate(i + 1, (2.5 * math.cos(a), 2.5 * math.sin(a), 1.0), a + math.pi / 2, "tall", tall)
        for i, a in enumerate(np.linspace(0, 2 * math.pi, 6, endpoint=False))
    )
    poles = tuple(Obstacle((x, y)) for x in (-2.25, -0.75, 0.75, 2.25) for y in (-1.5, -0.5, 0.5,
                                                                                   1.5))
    return Track("bench-forest", base.arena, base.start_pos, gates, poles, margins=base.margins)


def time_checkers(track: Track, n: int, n_fcl: int, n_scalar: int, max_length: float,
                  seed: int, repeats: int) -> list[Rate]:
    """Batch, scalar and FCL rates on both segment sets of `track`."""
    world, fw = World.from_track(track), FclWorld.from_track(track)
    rates = []
    for label, (p0, p1) in segment_sets(world, n, max_length, seed).items():
        a0, a1 = p0[:n_scalar].tolist(), p1[:n_scalar].tolist()

        def scalar(a0=a0, a1=a1) -> None:
            for a, b in zip(a0, a1, strict=True):
                world.segment_collides(a, b)

        rates += [
            Rate(track.name, label, "analytic batch", n,
                 _best(lambda p0=p0, p1=p1: world.segments_collide(p0, p1), repeats)),
            Rate(track.name, label, "analytic scalar", n_scalar, _best(scalar, repeats)),
            Rate(track.name, label, "FclWorld", n_fcl,
                 _best(lambda p0=p0, p1=p1: fw.segments_collide(p0[:n_fcl], p1[:n_fcl]), 1)),
        ]
    return rates


def time_small_batches(track: Track, sizes: Sequence[int], calls: int, max_length: float,
                       seed: int, repeats: int) -> list[str]:
    """us per `segments_collide` call for planner-sized batches (N segments to one shared end,
    as RRT*'s candidate parents and rewires), small-batch path against the large-batch path
    (grid and slab culls) forced on the same segments, and N scalar calls."""
    import collision.world as cw

    world = World.from_track(track)
    rng = np.random.default_rng(seed)
    lo, hi = world.arena_low, world.arena_high
    lines = [f"{track.name}, small batches (N segments to one shared end, {calls} calls):"]
    for n in sizes:
        sets = []
        for _ in range(calls):
            end = rng.uniform(lo, hi)
            d = rng.normal(size=(n, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            sets.append((np.clip(end + d * rng.uniform(0.0, max_length, (n, 1)), lo, hi),
                         np.broadcast_to(end, (n, 3))))
        lists = [(a.tolist(), b.tolist()) for a, b in sets]

        def small(sets=sets) -> None:
            for a, b in sets:
                world.segments_collide(a, b)

        def large(sets=sets, small=cw._SMALL, loop=cw._LOOP) -> None:
            cw._SMALL = cw._LOOP = 0
            try:
                for a, b in sets:
                    world.segments_collide(a, b)
            finally:
                cw._SMALL, cw._LOOP = small, loop

        def scalar(lists=lists) -> None:
            for a, b in lists:
                for x, y in zip(a, b, strict=True):
                    world.segment_collides(x, y)

        t_small, t_large, t_scalar = (1e6 * _best(f, repeats) / calls
                                      for f in (small, large, scalar))
        lines.append(f"  N = {n:3d}: batch {t_small:7.1f} us/call, large-batch path "
                     f"{t_large:7.1f} us (x{t_large / t_small:4.1f}), {n} scalar calls "
                     f"{t_scalar:7.1f} us")
    return lines


def time_ompl(track: Track, n: int, max_length: float, seed: int, iterations: int) -> list[str]:
    """The motion validator through OMPL: checkMotion from Python and a counted RRT* run."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from collision.ompl_checkers import make_space_information

    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(seed)
    world = World.from_track(track)
    sp = make_space_information(world)
    p0, p1 = segment_sets(world, n, max_length, seed)[f"short (<= {max_length:g} m)"]
    s0 = [sp.state(p) for p in p0]
    s1 = [sp.state(p) for p in p1]
    si = sp.si
    calls0 = sp.validator.calls

    def motions(si=si, s0=s0, s1=s1) -> None:
        for a, b in zip(s0, s1, strict=True):
            si.checkMotion(a, b)

    t = _best(motions, 3)
    assert sp.validator.calls - calls0 == 3 * n, "si.checkMotion did not reach our validator"
    lines = [f"  si.checkMotion(s1, s2) from Python: {n / t:12,.0f} /s  {1e6 * t / n:7.2f} us"]
    start = track.takeoff_point
    goal = np.asarray(track.goal if track.goal is not None else track.gate(track.order[0]).center)
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(sp.state(start), sp.state(goal))
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    planner = og.RRTstar(si)
    planner.setRange(max_length)
    planner.setProblemDefinition(pdef)
    planner.setup()
    count = [0]

    def stop() -> bool:
        count[0] += 1
        return count[0] > iterations

    # time spent inside the analytic check during the run: wrap the world's scalar method
    inside = [0.0]
    exact = world.segment_collides

    def timed(a, b) -> bool:
        t = time.perf_counter()
        hit = exact(a, b)
        inside[0] += time.perf_counter() - t
        return hit

    world.segment_collides = timed
    motions0, states0 = sp.validator.calls, sp.checker.calls
    t0 = time.perf_counter()
    planner.solve(ob.PlannerTerminationCondition(stop))
    solve_s = time.perf_counter() - t0
    del world.segment_collides
    motions, states = sp.validator.calls - motions0, sp.checker.calls - states0
    calls = max(1, motions + states)
    lines.append(
        f"  RRT* ({iterations} iterations, takeoff -> goal): {solve_s:.3f} s for {motions} "
        f"checkMotion + {states} isValid calls from C++; the analytic check took "
        f"{1e6 * inside[0] / calls:.2f} us per call ({100 * inside[0] / solve_s:.0f}% of the run), "
        f"whole run / calls = {1e6 * solve_s / calls:.2f} us"
    )
    return lines


def report(rates: Sequence[Rate]) -> list[str]:
    lines = []
    groups = dict.fromkeys((r.track, r.segments) for r in rates)
    for track, segs in groups:
        rows = [r for r in rates if (r.track, r.segments) == (track, segs)]
        fcl = next(r for r in rows if r.path == "FclWorld")
        lines.append(f"{track}, {segs} segments:")
        for r in rows:
            ratio = r.per_second / fcl.per_second
            lines.append(
                f"  {r.path:16s} {r.per_second:12,.0f} segments/s  {r.us_per_segment:8.3f} us"
                f"  x{ratio:7.1f} FclWorld  (n = {r.n})"
            )
    return lines


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--track", help="track file (default: the embedded default track)")
    parser.add_argument("-n", type=int, default=200_000, help="segments for the batch path")
    parser.add_argument("--n-fcl", type=int, default=10_000, help="segments for FclWorld")
    parser.add_argument("--n-scalar", type=int, default=50_000, help="segments, scalar path")
    parser.add_argument("--max-length", type=float, default=0.5, help="short segments' length")
    parser.add_argument("--iterations", type=int, default=3000, help="RRT* iterations")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (best kept)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (OMPL needs >= 1)")
    parser.add_argument("--small-calls", type=int, default=300,
                        help="calls per size for the small-batch line (N = 1, 8, 32, 64)")


def run(args: argparse.Namespace) -> int:
    track = load_track(args.track or default_track_path())
    forest = forest_track()
    print(f"{track.name}: {len(track.gates)} gates, {len(track.obstacles)} poles; "
          f"{forest.name}: {len(forest.gates)} gates, {len(forest.obstacles)} poles")
    rates = []
    for t in (track, forest):
        rates += time_checkers(t, args.n, args.n_fcl, args.n_scalar, args.max_length, args.seed,
                               args.repeats)
    for line in report(rates):
        print(line)
    for line in time_small_batches(forest, (1, 8, 32, 64), args.small_calls, args.max_length,
                                   args.seed, args.repeats):
        print(line)
    print(f"OMPL motion validator on {track.name} (short segments):")
    for line in time_ompl(track, min(args.n_scalar, 20_000), args.max_length, args.seed,
                          args.iterations):
        print(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.bench_collision",
                                     description=__doc__.splitlines()[0])
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
