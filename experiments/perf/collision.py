"""How fast the collision checkers are: the compiled kernel beside FCL, the reference.

`python -m experiments.perf.collision` (or `gateplan bench-collision`) times, on the same
segments in the same process:
- the kernel's batch (`World.segments_collide`, N segments in one call),
- one segment from Python (`World.segment_collides`, one call per segment),
- one segment inside compiled code (an njit loop calling `collision.kernel.segment_hits`),
- planner-sized batches (1-64 segments to one shared end, one `segments_collide` call each),
- `FclWorld.segments_collide` (python-fcl, the reference and the baseline of every ratio) on
  the same segments, with the count of segments on which the two answers agree,
- the OMPL motion validator as OMPL calls it: `si.checkMotion(s1, s2)` from Python, and
  validator calls per second during a real RRT* run, against FclWorld's rate,
- the kernel's compile cost: first use with an empty numba cache (as after an install) against
  later runs, each in a fresh process (`NUMBA_CACHE_DIR` set to a temporary directory).
Segments: starts uniform in the arena, directions uniform on the sphere, lengths uniform in
[0, max_length] (RRT-like steps by default); a second set with both endpoints uniform ("long").
Timings are the best of `repeats` runs in CPU time of this process (`time.process_time`: every
path here runs on one thread, and CPU time is far less disturbed than wall time when the
machine is shared); the ratios (measured in the same run) matter more than the absolute rates.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from collision import World, kernel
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
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def forest_track() -> Track:
    """A shipped track with 16 poles and 6 gates, else one built here (the targets' track)."""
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
    poles = tuple(
        Obstacle((x, y)) for x in (-2.25, -0.75, 0.75, 2.25) for y in (-1.5, -0.5, 0.5, 1.5)
    )
    return Track("bench-forest", base.arena, base.start_pos, gates, poles, margins=base.margins)


@njit(cache=True)
def _compiled_loop(p0, p1, geo):
    """Segments that collide, one `kernel.segment_hits` call each, inside compiled code."""
    hits = 0
    for i in range(p0.shape[0]):
        hits += kernel.segment_hits(p0[i, 0], p0[i, 1], p0[i, 2], p1[i, 0], p1[i, 1], p1[i, 2], geo)
    return hits


def time_checkers(
    track: Track, n: int, n_fcl: int, n_scalar: int, max_length: float, seed: int, repeats: int
) -> tuple[list[Rate], list[str]]:
    """Kernel and FCL rates on both segment sets of `track`, and how often their answers agree."""
    world, fw = World.from_track(track), FclWorld.from_track(track)
    worlds = [("kernel", world)]
    rates, notes = [], []
    for label, (p0, p1) in segment_sets(world, n, max_length, seed).items():
        a0, a1 = p0[:n_scalar].tolist(), p1[:n_scalar].tolist()
        answers = []
        for name, w in worlds:

            def one(a0=a0, a1=a1, w=w) -> None:
                for a, b in zip(a0, a1, strict=True):
                    w.segment_collides(a, b)

            answers.append(w.segments_collide(p0, p1))
            rates += [
                Rate(
                    track.name,
                    label,
                    f"{name} batch",
                    n,
                    _best(lambda p0=p0, p1=p1, w=w: w.segments_collide(p0, p1), repeats),
                ),
                Rate(track.name, label, f"{name} one from Python", n_scalar, _best(one, repeats)),
            ]
        geo = world.geometry
        _compiled_loop(p0[:2], p1[:2], geo)
        rates.append(
            Rate(
                track.name,
                label,
                "kernel in njit loop",
                n,
                _best(lambda p0=p0, p1=p1, g=geo: _compiled_loop(p0, p1, g), repeats),
            )
        )
        rates.append(
            Rate(
                track.name,
                label,
                "FclWorld",
                n_fcl,
                _best(lambda p0=p0, p1=p1: fw.segments_collide(p0[:n_fcl], p1[:n_fcl]), repeats),
            )
        )
        agree = int(np.sum(answers[0][:n_fcl] == fw.segments_collide(p0[:n_fcl], p1[:n_fcl])))
        notes.append(
            f"{track.name}, {label}: kernel and FclWorld agree on {agree} of {n_fcl} segments"
        )
    return rates, notes


def time_small_batches(
    track: Track, sizes: Sequence[int], calls: int, max_length: float, seed: int, repeats: int
) -> list[str]:
    """us per `segments_collide` call for planner-sized batches (N segments to one shared end,
    as RRT*'s candidate parents and rewires), kernel against FclWorld."""
    world, fcl_world = World.from_track(track), FclWorld.from_track(track)
    rng = np.random.default_rng(seed)
    lo, hi = world.arena_low, world.arena_high
    lines = [f"{track.name}, small batches (N segments to one shared end, {calls} calls):"]
    for n in sizes:
        sets = []
        for _ in range(calls):
            end = rng.uniform(lo, hi)
            d = rng.normal(size=(n, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            sets.append(
                (
                    np.clip(end + d * rng.uniform(0.0, max_length, (n, 1)), lo, hi),
                    np.broadcast_to(end, (n, 3)),
                )
            )

        def batches(w, sets=sets) -> None:
            for a, b in sets:
                w.segments_collide(a, b)

        t_new = 1e6 * _best(lambda: batches(world), repeats) / calls
        t_fcl = 1e6 * _best(lambda: batches(fcl_world), repeats) / calls
        lines.append(
            f"  N = {n:3d}: kernel {t_new:7.2f} us/call, FclWorld {t_fcl:8.2f} us "
            f"(kernel x{t_fcl / t_new:5.1f} faster)"
        )
    return lines


def _ompl_rates(
    track: Track, make_space, world, n: int, max_length: float, seed: int, iterations: int
) -> tuple[float, float, int]:
    """(checkMotion calls/s from Python, validator calls/s during RRT*, RRT* calls)."""
    from ompl import base as ob
    from ompl import geometric as og

    sp = make_space(world)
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
    si.isValid(s0[0])  # first use of the state checker outside the timed run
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

    before = sp.checks
    t0 = time.process_time()
    planner.solve(ob.PlannerTerminationCondition(stop))
    solve_s = time.process_time() - t0
    calls = sp.checks - before
    return n / t, calls / solve_s, calls


def time_ompl(
    track: Track, n: int, max_length: float, seed: int, iterations: int, fcl_rate: float
) -> list[str]:
    """The validators through OMPL, against FclWorld's batch rate (`fcl_rate` segments/s,
    measured in this process) on the same kind of segments."""
    from ompl import util as ou

    from collision.ompl_checkers import make_space_information

    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(seed)  # once per process (OMPL refuses later seeds): the runs' samples differ
    routes = [("kernel", make_space_information, World.from_track(track))]
    got = {
        name: _ompl_rates(track, make, w, n, max_length, seed, iterations)
        for name, make, w in routes
    }
    lines = []
    for name, (motion, during, calls) in got.items():
        line = (
            f"  {name:6s}: si.checkMotion from Python {motion:12,.0f} /s "
            f"({1e6 / motion:5.2f} us); RRT* ({iterations} iterations): {calls} validator "
            f"calls from C++, {during:12,.0f} calls/s (whole run, planner included)"
        )
        lines.append(line)
        lines.append(
            f"  {name} / FclWorld batch: checkMotion x{motion / fcl_rate:.2f}, "
            f"RRT* calls/s x{during / fcl_rate:.2f}"
        )
    return lines


_FIRST_USE = """
import time
t, c = time.perf_counter(), time.process_time()
import numpy as np
from collision import World
from experiments.tracks import default_track_path, load_track
w = World.from_track(load_track(default_track_path()))
p = np.zeros((2, 3))
w.segment_collides((0.0, 0.0, 1.0), (1.0, 1.0, 1.0)); w.point_collides((0.0, 0.0, 1.0))
w.segments_collide(p, p); w.points_collide(p); w.segments_hit_parts(p, p)
print(time.perf_counter() - t, time.process_time() - c)
"""


def first_use(script: str, runs: int = 2) -> tuple[tuple[float, float], tuple[float, float]]:
    """(wall, CPU) seconds of `script` (which prints them) in a fresh process: with an empty
    numba cache (the first run after an install compiles and writes it), then the best of
    `runs` later runs with that cache."""
    root = str(Path(kernel.__file__).resolve().parent.parent)
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache:
        env = {
            **os.environ,
            "NUMBA_CACHE_DIR": cache,
            "PYTHONPATH": os.pathsep.join([root, os.environ.get("PYTHONPATH", "")]),
        }
        times = []
        for _ in range(1 + runs):
            run = subprocess.run(
                [sys.executable, "-c", script],
                env=env,
                cwd=root,
                capture_output=True,
                text=True,
                check=True,
            )
            times.append(tuple(float(v) for v in run.stdout.split()[-2:]))
    return times[0], min(times[1:], key=lambda t: t[1])


def first_use_line(cold: tuple[float, float], warm: tuple[float, float], what: str) -> str:
    return (
        f"  first run (empty cache, compiles): {cold[1]:.2f} s CPU ({cold[0]:.2f} s wall); "
        f"later runs (cached): {warm[1]:.2f} s CPU ({warm[0]:.2f} s wall); compile cost "
        f"paid once: {cold[1] - warm[1]:.2f} s CPU ({what})"
    )


def time_compile(runs: int = 2) -> list[str]:
    """Seconds from a fresh process to the first answer of every World query, cold and cached."""
    cold, warm = first_use(_FIRST_USE, runs)
    return [first_use_line(cold, warm, "import, World, first call of each query")]


def report(rates: Sequence[Rate]) -> list[str]:
    lines = []
    groups = dict.fromkeys((r.track, r.segments) for r in rates)
    for track, segs in groups:
        rows = [r for r in rates if (r.track, r.segments) == (track, segs)]
        fcl = next(r for r in rows if r.path == "FclWorld")
        lines.append(f"{track}, {segs} segments:")
        for r in rows:
            line = (
                f"  {r.path:21s} {r.per_second:13,.0f} segments/s  {r.us_per_segment:8.3f} us"
                f"  x{r.per_second / fcl.per_second:8.1f} FclWorld"
            )
            lines.append(line + f"  (n = {r.n})")
    return lines


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--track", help="track file (default: the embedded default track)")
    parser.add_argument("-n", type=int, default=1_000_000, help="segments for the batch path")
    parser.add_argument("--n-fcl", type=int, default=10_000, help="segments for FclWorld")
    parser.add_argument(
        "--n-scalar", type=int, default=100_000, help="segments for one-at-a-time calls from Python"
    )
    parser.add_argument("--max-length", type=float, default=0.5, help="short segments' length")
    parser.add_argument("--iterations", type=int, default=3000, help="RRT* iterations")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (best kept)")
    parser.add_argument("--seed", type=int, default=1, help="random seed (OMPL needs >= 1)")
    parser.add_argument(
        "--small-calls",
        type=int,
        default=300,
        help="calls per size for the small-batch line (N = 1, 8, 32, 64)",
    )
    parser.add_argument(
        "--compile-cost",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="measure the first run with an empty numba cache (fresh processes)",
    )


def run(args: argparse.Namespace) -> int:
    track = load_track(args.track or default_track_path())
    forest = forest_track()
    print(
        f"{track.name}: {len(track.gates)} gates, {len(track.obstacles)} poles; "
        f"{forest.name}: {len(forest.gates)} gates, {len(forest.obstacles)} poles"
    )
    rates, notes = [], []
    for t in (track, forest):
        r, n = time_checkers(
            t, args.n, args.n_fcl, args.n_scalar, args.max_length, args.seed, args.repeats
        )
        rates += r
        notes += n
    for line in report(rates) + notes:
        print(line)
    for line in time_small_batches(
        forest, (1, 8, 32, 64), args.small_calls, args.max_length, args.seed, args.repeats
    ):
        print(line)
    print(f"OMPL validators on {track.name} (short segments):")
    short = f"short (<= {args.max_length:g} m)"
    fcl = next(r for r in rates if (r.track, r.segments, r.path) == (track.name, short, "FclWorld"))
    for line in time_ompl(
        track,
        min(args.n_scalar, 20_000),
        args.max_length,
        args.seed,
        args.iterations,
        fcl.per_second,
    ):
        print(line)
    if args.compile_cost:
        print("Kernel compile cost (fresh processes, NUMBA_CACHE_DIR empty at first):")
        for line in time_compile():
            print(line)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        allow_abbrev=False,
        prog="python -m experiments.perf.collision",
        description=__doc__.splitlines()[0],
    )
    add_arguments(parser)
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
