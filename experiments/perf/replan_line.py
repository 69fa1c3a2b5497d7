"""The racing line in flight: how long re-solving the remaining gates from a state takes.

    python -m experiments.perf.replan_line [--track NAME] [--trials N] [--step S] [--seed N]
        [--again S]

Plans the track as `gateplan race --uncertainty replan --trajectory time-optimal` does (the
nominal world, the trajectory from the ground), then for each of the first N true tracks of
the seed and every S seconds along the first trajectory replans the rest of the race as a
replan in flight would, with everything of the true track known (`planners.replan.replan_rest`
from the reference's position and velocity at that moment, on past the last gate and keeping
the leg paths still free as flights do: `InFlight(run_out, reuse)`): once with the spline (the
baseline, in the same process) and once with `--trajectory time-optimal`, which re-solves the
compiled racing line from that state (bounded: `planners.motion.racing_line.IN_FLIGHT`; no
wall-clock deadline, so the same lines on any machine), or keeps the spline and says why.
Where that made a line, the replan is asked again `--again` s along it (as the next
observation asks a flight), cold and started from the line flown (`InFlight(seed=True)`,
`planners.motion.racing_warm`), back to back. Printed: how many re-solves made a line, the
line's re-solve CPU time (median, p90, max, share under 50 ms; `time.process_time` of this
process, so a shared machine slows it little), the same line's before its polish stages (the
verified line, asked again with a wait no stage fits in), the share made within the flight's
wait (`LINE_WAIT_S`, wall time) and how much longer the rest it flies at the deadline is than
with every polish stage (the polish after it takes over later), the whole replan's CPU time
with and without the line, the started re-solves' CPU and lap against the cold ones (ratios),
and the fallback reasons. Target (issue 20, idle machine): the line's re-solve <= 50 ms median.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

import numpy as np

from collision.world import World
from experiments.flight import racing_options
from experiments.flight.sensing import plan_leg_paths, replan_world
from experiments.flight.settings import FlightSettings
from experiments.pipeline import flown_plan, race
from experiments.settings import RaceSettings
from experiments.tracks import load_track
from experiments.trials import true_track
from planners.legs import race_legs
from planners.replan import LINE_WAIT_S, InFlight, free_approaches, replan_rest
from planners.settings import PlanSettings

NO_WAIT = 1e-9  # s: a replan's wait in which no polish stage is begun


def _states(traj, step: float) -> list[float]:
    """Times along `traj` (its own clock) before its last gate, every `step` seconds."""
    return [float(t) for t in np.arange(step, traj.lap_duration - 0.05, step)]


def _replan(known, plan: PlanSettings, limits, traj, t: float, index: int, racing, flight,
            first: int = 0, wait: float | None = None):  # fmt: skip
    """One replan from `traj`'s reference at `t`, as `Replanner.step` asks for it (`first`:
    the race order's index of `traj`'s first gate; `wait`: the replan's line wait, None: no
    deadline): (result, CPU seconds)."""
    next_gate = first + int(np.sum(np.asarray(traj.gate_times) <= t))
    legs = free_approaches(
        known, race_legs(known, plan.approach), next_gate, World.from_track(known.nominal())
    )
    ends = [traj.states(t)[0][0]] + [leg.goal for leg in legs[next_gate:]]
    world = replan_world(known, np.array(ends))
    c0 = time.process_time()
    res = replan_rest(known, world, plan, limits, traj, t, next_gate, index, legs, racing,
                      line_wait_s=wait, flight=flight)  # fmt: skip
    return res, time.process_time() - c0


def _pct(xs: list[float]) -> str:
    if not xs:
        return "-"
    a = 1e3 * np.asarray(xs)
    return (
        f"median {np.median(a):7.1f} ms, p90 {np.percentile(a, 90):7.1f} ms, "
        f"max {a.max():7.1f} ms, {np.mean(a < 50.0):4.0%} under 50 ms (n={len(a)})"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.perf.replan_line", allow_abbrev=False)
    ap.add_argument("--track", default="lsy-level2")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--step", type=float, default=0.5, help="s between the states tried")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--again", type=float, default=0.2, help="s along a line made to replan")
    args = ap.parse_args(argv)
    track = load_track(args.track)
    settings = RaceSettings(
        plan=PlanSettings(seed=args.seed),
        flight=FlightSettings(method="time-optimal"),
        uncertainty="replan",
    )
    base = race(track, settings, until="trajectory")
    traj = base.trajectory
    if traj is None:
        print(f"{args.track}: the race could not be planned: {base.plan.failure}")
        return 3
    spline_limits = settings.flight.trajectory.model_copy(update={"method": "spline"})
    line_limits = settings.flight.trajectory
    racing = racing_options()
    flown = flown_plan(base.plan, World.from_track(track.nominal()), settings.flight)
    flight = InFlight(settings.flight.from_ground, plan_leg_paths(flown))
    started = InFlight(flight.run_out, flight.reuse, seed=True)
    # compile once
    _replan(track.nominal(), settings.plan, line_limits, traj, 0.5, 0, racing, flight)
    line_cpu, spline_cpu, with_line, made, unpolished = [], [], [], [], []
    at_wait: list[float] = []  # per line made: the rest's duration at the wait / without one
    again: list[tuple[float, float, float, float]] = []  # cold CPU, lap; started CPU, lap
    reasons: Counter[str] = Counter()
    for k in range(args.trials):
        known = true_track(track, args.seed, k, settings.plan.approach).nominal()
        for i, t in enumerate(_states(traj, args.step)):
            spline, cs = _replan(known, settings.plan, spline_limits, traj, t, i, None, flight)
            line, cl = _replan(known, settings.plan, line_limits, traj, t, i, racing, flight)
            if spline.trajectory is None or line.trajectory is None:
                continue
            spline_cpu.append(cs)
            with_line.append(cl)
            if line.line_cpu_s is not None:
                line_cpu.append(line.line_cpu_s)
            if line.line_fallback:
                reasons[line.line_fallback.split(" near ")[0][:90]] += 1
            else:
                made.append(line.line_cpu_s)
                # the same line with no polish stage begun (a wait no stage fits in): what a
                # flight under the wait can have first, the polish coming after it
                bare = _replan(known, settings.plan, line_limits, traj, t, i, racing, flight,
                               wait=NO_WAIT)[0]  # fmt: skip
                if bare.later is not None:
                    unpolished.append(bare.line_cpu_s)
                # under the flight's wait (wall time: this machine's load counts): made in time
                # or not, and what flies at the deadline against the line made without one
                waited = _replan(known, settings.plan, line_limits, traj, t, i, racing, flight,
                                 wait=LINE_WAIT_S)[0]  # fmt: skip
                if waited.trajectory is not None and not waited.line_fallback:
                    at_wait.append(waited.trajectory.lap_duration / line.trajectory.lap_duration)
                else:
                    at_wait.append(np.nan)
                first = int(np.sum(np.asarray(traj.gate_times) <= t))
                ask = (known, settings.plan, line_limits, line.trajectory, args.again, i + 1)
                pair = [_replan(*ask, racing, how, first)[0] for how in (flight, started)]
                if all(r.trajectory is not None and not r.line_fallback for r in pair):
                    again.append(
                        tuple(x for r in pair for x in (r.line_cpu_s, r.trajectory.lap_duration))
                    )
    n = len(spline_cpu)
    print(
        f"{args.track}: {args.trials} true tracks x every {args.step} s along the first "
        f"trajectory ({traj.lap_duration:.2f} s lap, {traj.method}) = {n} in-flight replans; "
        "CPU time (time.process_time)"
    )
    print(f"  racing line made     {len(made)}/{n}")
    print(f"  line re-solve        {_pct(line_cpu)}  (every try, made or not)")
    print(f"  line re-solve, made  {_pct(made)}")
    print(f"  verified, unpolished {_pct(unpolished)}  (the line before its polish stages)")
    if at_wait:
        w = np.asarray(at_wait)
        ok = w[np.isfinite(w)]
        print(
            f"  under the {1e3 * LINE_WAIT_S:.0f} ms wait   {len(ok)}/{len(w)} made in time (wall "
            f"time); their rest {np.mean(ok) if len(ok) else np.nan:.3f}x as long as with "
            "every polish stage (mean)"
        )
    print(f"  replan, spline       {_pct(spline_cpu)}  (baseline)")
    print(f"  replan, time-optimal {_pct(with_line)}")
    if spline_cpu:
        ratio = np.median(with_line) / max(np.median(spline_cpu), 1e-9)
        print(f"  ratio                {ratio:.2f}x the spline replan (medians)")
    if again:
        a = np.asarray(again)
        print(f"  again {args.again} s on, cold    {_pct(list(a[:, 0]))}  (baseline)")
        print(f"  again, started from the line {_pct(list(a[:, 2]))}")
        print(
            f"  started / cold       CPU {a[:, 2].sum() / a[:, 0].sum():.3f} (sums), "
            f"{np.median(a[:, 2]) / np.median(a[:, 0]):.3f} (medians); lap mean "
            f"{np.mean(a[:, 3] / a[:, 1]):.4f}, worst {np.max(a[:, 3] / a[:, 1]):.4f}"
        )
    for why, count in reasons.most_common(6):
        print(f"  spline kept          {count} x {why}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
