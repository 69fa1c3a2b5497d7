"""The three uncertainty policies on lsy level 1, level 2 and the AER1217 course: success over N
trials.

    python -m experiments.perf.uncertainty --trials 100
    python -m experiments.perf.uncertainty --trials 100 --tracks lsy-level2 --policies replan \
        --latency 0.05

lsy level 1 is lsy_drone_racing's own `config/level1.toml` (kept as a test fixture,
tests/experiments/peer_files/lsy_level1.toml): its start pose, mass, inertia, action noise and
force disturbance are drawn per trial. `--latency SECONDS` makes every replan take exactly that
long in simulated time (the figures no longer depend on the machine's load); the default,
measured, flies each replan's real wall time.

Every policy flies the same true tracks (trial k of seed 0 draws them, independent of the
planner), at the default flight limits with our planner's convergence stop. Printed per track
and policy: the success rate with its 95 % Wilson interval, mean and median lap over the
successful trials, the replans' median and max latency, and the median latency as a ratio of the
initial plan + trajectory time of the same runs (measured in this process). A policy that
cannot fly a track (inflate, where the inflation closes a gate) says so.

The lap is clocked from the start of the track phase (the drone hovering at the takeoff point
after a 2 s takeoff and 0.5 s hover) to the last gate's crossing; the lsy leaderboards clock
from the start of the episode (the drone on the ground), so their times include the climb.
Targets (issue 10): level 2 replan >= 95 % success; AER1217 replan >= inflate success with a
shorter mean lap; median replan latency <= 20 ms.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path

from experiments.pipeline import race
from experiments.settings import RaceSettings
from experiments.tracks import load_track
from experiments.trials import summarize, trial_row, wilson
from planners.errors import TrackError

LSY_LEVEL1 = str(
    Path(__file__).resolve().parents[2] / "tests" / "experiments" / "peer_files" / "lsy_level1.toml"
)
TRACKS = (LSY_LEVEL1, "lsy-level2", "aer1217")
POLICIES = ("inflate", "nominal", "replan")


def run(track_name: str, policy: str, trials: int, seed: int, latency="measured") -> dict:
    track = load_track(track_name)
    rows, plan_s = [], []
    for k in range(trials):
        try:
            result = race(
                track,
                RaceSettings(
                    uncertainty=policy,
                    trial=k,
                    plan={"seed": seed},
                    flight={"latency": latency},
                ),
            )
        except TrackError as e:
            return {"unflyable": e.lines[0].split(": ", 2)[-1]}
        rows.append(trial_row(k, result))
        plan_s.append(sum(s.seconds for s in result.stages if s.name in ("plan", "trajectory")))
    out = summarize(rows)
    out["plan_s"] = statistics.median(plan_s)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False, description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="true tracks per policy (default 20)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tracks", nargs="*", default=list(TRACKS))
    ap.add_argument("--policies", nargs="*", default=list(POLICIES), choices=POLICIES)
    ap.add_argument("--latency", default="measured", help="measured (default) or SECONDS")
    args = ap.parse_args(argv)
    latency = args.latency if args.latency == "measured" else float(args.latency)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{args.trials} trials of seed {args.seed}, biased-rrtstar (convergence stop), "
        f"default flight limits (v_max 4 m/s, a_max 8 m/s^2), replan latency {latency}, "
        f"load average {load:.1f} on {os.cpu_count()} cores at the start"
    )
    print(
        f"{'track':<11} {'policy':<8} {'success':>8} {'95% Wilson':>13} {'mean lap':>9} "
        f"{'median':>8} {'replans':>8} {'lat med':>8} {'lat max':>8} {'lat/plan':>8}  "
        "failures"
    )
    for path in args.tracks:
        name = Path(path).stem if path.endswith((".toml", ".yaml")) else path
        for policy in args.policies:
            t0 = time.perf_counter()
            s = run(path, policy, args.trials, args.seed, latency)
            if "unflyable" in s:
                print(f"{name:<11} {policy:<8} {'cannot fly':>8}: {s['unflyable']}")
                continue
            lo, hi = wilson(s["successes"], s["trials"])

            def f(x, scale=1.0, unit=""):
                return "-" if x is None else f"{x * scale:.{1 if unit else 3}f}{unit}"

            ratio = (
                s["median_replan_latency_s"] / s["plan_s"]
                if s["median_replan_latency_s"] is not None
                else None
            )
            fails = ", ".join(f"{n} {c}" for c, n in list(s["failures"].items())[:3])
            print(
                f"{name:<11} {policy:<8} {100 * s['success_rate']:>7.1f}% "
                f"{100 * lo:>5.1f}-{100 * hi:>5.1f}% {f(s['mean_lap_s']):>9} "
                f"{f(s['median_lap_s']):>8} {s['replans']:>8} "
                f"{f(s['median_replan_latency_s'], 1e3, 'ms'):>8} "
                f"{f(s['max_replan_latency_s'], 1e3, 'ms'):>8} {f(ratio):>8}  {fails}"
                f"  [{time.perf_counter() - t0:.0f} s]",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
