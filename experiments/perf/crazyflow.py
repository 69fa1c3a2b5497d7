"""A trial set in crazyflow, batched, against PyBullet one by one: wall times and results.

    python -m experiments.perf.crazyflow --trials 100 --baseline 10

Plans lsy level 2 once (seed 0, `nominal`: the trials differ only in the true track), then, in
this process: PyBullet flies the first `--baseline` trials one after another (the baseline);
crazyflow flies all `--trials` as one batched simulation (`fly_batch`: commands, one child
process, judging), with its phases timed; and crazyflow flies `--single` trials one by one
(each its own child), for the batch's gain. Printed: each wall time, per trial and as a ratio
to the PyBullet baseline per trial, and per simulator the success rate and mean lap / race
time over its successful trials. The machine's load counts: the ratios are what to compare.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    ap.add_argument("--track", default="lsy-level2")
    ap.add_argument("--uncertainty", default="nominal", choices=("nominal", "inflate"))
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--baseline", type=int, default=10, help="PyBullet trials one by one")
    ap.add_argument("--single", type=int, default=2, help="crazyflow trials one by one")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from experiments.flight import crazyflow_flight as cf
    from experiments.flight.settings import FlightSettings
    from experiments.pipeline import race, race_trials
    from experiments.settings import RaceSettings
    from experiments.tracks import load_track
    from experiments.trials import summarize, trial_row, true_track

    cf.require()
    track = load_track(args.track)
    pyb = RaceSettings(uncertainty=args.uncertainty, plan={"seed": args.seed})
    cfy = pyb.model_copy(update={"flight": FlightSettings(sim="crazyflow")})
    print(
        f"{track.name}, {args.uncertainty}, seed {args.seed}; XLA_FLAGS="
        f"{os.environ.get('XLA_FLAGS', '(unset: the child sets one CPU device)')}, "
        f"CPUs allowed {len(os.sched_getaffinity(0))}, load {os.getloadavg()[0]:.1f}"
    )

    t0 = time.perf_counter()
    pb_rows = [trial_row(k, r) for k, r in enumerate(race_trials(track, pyb, range(args.baseline)))]
    pb_s = (time.perf_counter() - t0) / max(1, args.baseline)
    print(f"pybullet one by one: {args.baseline} trials, {pb_s:.2f} s per trial (baseline 1.00)")

    base = race(track, cfy, until="trajectory")
    p = cfy.plan
    truths = [true_track(track, p.seed, k, p.approach) for k in range(args.trials)]
    t0 = time.perf_counter()
    flights = cf.fly_batch([base.trajectory] * args.trials, truths, cfy.flight)
    batch_s = time.perf_counter() - t0
    per = batch_s / args.trials
    print(
        f"crazyflow batched:   {args.trials} worlds in {batch_s:.2f} s, {per:.3f} s per trial "
        f"({per / pb_s:.3f} x the baseline)"
    )
    if args.single:
        t0 = time.perf_counter()
        for k in range(args.single):
            race(track, cfy.model_copy(update={"trial": k}))
        one = (time.perf_counter() - t0) / args.single
        print(
            f"crazyflow one by one: {args.single} trials, {one:.2f} s per trial "
            f"({one / pb_s:.2f} x the baseline; batched is {one / per:.1f} x faster per trial)"
        )

    def line(name: str, rows: list[dict]) -> str:
        s = summarize(rows)
        race_s = [
            r["lap_time_s"] + cfy.flight.takeoff_duration + cfy.flight.hover_s
            for r in rows
            if r["success"] and r["lap_time_s"] is not None
        ]
        lap = "-" if s["mean_lap_s"] is None else f"{s['mean_lap_s']:.3f} s"
        mean_race = f"{statistics.mean(race_s):.3f} s" if race_s else "-"
        return (
            f"  {name:<10} success {s['successes']}/{s['trials']} "
            f"({100 * s['success_rate']:.1f} %), mean lap {lap}, mean race {mean_race}; "
            f"failures {dict(list(s['failures'].items())[:3])}"
        )

    cf_rows = []
    for k, f in enumerate(flights):
        res = type(base)(base.plan, base.trajectory, f, base.stages, cfy, truths[k])
        cf_rows.append(trial_row(k, res))
    print(line("pybullet", pb_rows))
    print(line("crazyflow", cf_rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
