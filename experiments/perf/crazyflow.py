"""A trial set in crazyflow, batched, against PyBullet one by one: wall times and results.

    python -m experiments.perf.crazyflow --trials 100 --baseline 10
    python -m experiments.perf.crazyflow --uncertainty replan --trials 20 --baseline 5
    python -m experiments.perf.crazyflow --tracking

`--tracking` flies the seed's spline over the nominal default track and the `--track` in both
simulators and prints each flight's mean and max tracking error over the track phase (what
`experiments/flight/README.md` quotes), then stops.

Plans lsy level 2 once (seed 0, `nominal` by default: the trials differ only in the true
track), then, in this process: PyBullet flies the first `--baseline` trials one after another
(the baseline); crazyflow flies all `--trials` together in one child (`race_trials`: one
batched simulation, or with `replan` the worlds advancing a control step at a time, each
replanning on its own), plan included; and crazyflow flies `--single` trials one by one (each
its own child), for the gain of flying together. Printed: each wall time, per trial and as a
ratio to the PyBullet baseline per trial, and per simulator the success rate and mean lap /
race time over its successful trials. The machine's load counts: the ratios are what to
compare. `replan` uses a fixed 0.05 s latency, so both simulators replan alike.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    ap.add_argument("--track", default="lsy-level2")
    ap.add_argument("--uncertainty", default="nominal", choices=("nominal", "inflate", "replan"))
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--baseline", type=int, default=10, help="PyBullet trials one by one")
    ap.add_argument("--single", type=int, default=2, help="crazyflow trials one by one")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tracking", action="store_true", help="tracking errors only")
    args = ap.parse_args(argv)
    if args.tracking:
        return tracking(args.track, args.seed)

    from experiments.flight import crazyflow_flight as cf
    from experiments.flight.settings import FlightSettings
    from experiments.pipeline import race, race_trials
    from experiments.settings import RaceSettings
    from experiments.tracks import load_track
    from experiments.trials import summarize, trial_row

    cf.require()
    track = load_track(args.track)
    latency = {"latency": 0.05} if args.uncertainty == "replan" else {}
    pyb = RaceSettings(
        uncertainty=args.uncertainty, plan={"seed": args.seed}, flight=FlightSettings(**latency)
    )
    cfy = pyb.model_copy(update={"flight": FlightSettings(sim="crazyflow", **latency)})
    print(
        f"{track.name}, {args.uncertainty}, seed {args.seed}; XLA_FLAGS="
        f"{os.environ.get('XLA_FLAGS', '(unset: the child sets one CPU device)')}, "
        f"CPUs allowed {len(os.sched_getaffinity(0))}, load {os.getloadavg()[0]:.1f}"
    )

    t0 = time.perf_counter()
    pb_rows = [trial_row(k, r) for k, r in enumerate(race_trials(track, pyb, range(args.baseline)))]
    pb_s = (time.perf_counter() - t0) / max(1, args.baseline)
    print(f"pybullet one by one: {args.baseline} trials, {pb_s:.2f} s per trial (baseline 1.00)")

    t0 = time.perf_counter()
    together = race_trials(track, cfy, range(args.trials))
    batch_s = time.perf_counter() - t0
    per = batch_s / args.trials
    print(
        f"crazyflow together:  {args.trials} worlds in {batch_s:.2f} s, {per:.3f} s per trial "
        f"({per / pb_s:.3f} x the baseline)"
    )
    if args.single:
        t0 = time.perf_counter()
        for k in range(args.single):
            race(track, cfy.model_copy(update={"trial": k}))
        one = (time.perf_counter() - t0) / args.single
        print(
            f"crazyflow one by one: {args.single} trials, {one:.2f} s per trial "
            f"({one / pb_s:.2f} x the baseline; together is {one / per:.1f} x faster per trial)"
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

    cf_rows = [trial_row(k, r) for k, r in enumerate(together)]
    print(line("pybullet", pb_rows))
    print(line("crazyflow", cf_rows))
    return 0


def tracking(name: str, seed: int) -> int:
    """Mean / max tracking error of the nominal spline in both simulators."""
    from experiments.flight import crazyflow_flight as cf
    from experiments.flight import fly_trajectory
    from experiments.pipeline import race
    from experiments.settings import RaceSettings
    from experiments.tracks import default_track_path, load_track

    cf.require()
    for track in (load_track(default_track_path()), load_track(name).nominal()):
        settings = RaceSettings(uncertainty="nominal", plan={"seed": seed})
        traj = race(track, settings, until="trajectory").trajectory
        for sim, f in (
            ("pybullet", fly_trajectory(traj, track)),
            ("crazyflow", cf.fly_trajectory_crazyflow(traj, track)),
        ):
            print(
                f"{track.name:<12} {sim:<9} tracking error mean "
                f"{100 * f.mean_tracking_error_m:.1f} cm, max {100 * f.max_tracking_error_m:.1f} "
                f"cm; {'success' if f.success else 'failed: ' + f.failure[:60]}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
