"""True tracks drawn per trial, and the statistics of many trials.

Trial k of seed s flies a true track drawn from the track's `Uncertainty` by a generator seeded
with (s, k, attempt) alone: never by the planner's generator, so every planner and every policy
flies the same true tracks for the same (seed, trial). A draw that is not a valid track (a gate
moved into a pole, an approach point out of the arena, ...) is redrawn with the next attempt,
so the redraws are deterministic too.

What is drawn: every gate's and pole's pose (x, y, z, yaw, roll, pitch offsets), the drone's
start pose, its mass and inertia, and the seed of the per-step action noise and force / torque
disturbances the flight draws (`FlightConditions`). A track whose `per_trial` is off
(safe-control-gym's `reseed_on_reset`: the generator is re-seeded at every episode) flies trial
0's draw in every trial.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np

from collision.gates import DEFAULT_APPROACH
from collision.track import FlightConditions, Gate, Obstacle, PoseBounds, Track, VehicleBounds
from planners.errors import TrackError

MAX_ATTEMPTS = 100  # draws of one trial before the track's bounds are declared unflyable
_STREAM = 0x7472  # separates the trial generator's entropy from any other use of the seed


# The vehicle's bounds a trial flies as declared (noise and disturbances, drawn in flight): the
# fields `VehicleBounds` and `FlightConditions` share, by name.
_AS_DECLARED = tuple(
    f.name for f in fields(FlightConditions) if f.name in {g.name for g in fields(VehicleBounds)}
)


def _offset(rng: np.random.Generator, b: PoseBounds) -> list[float]:
    """x, y, z, yaw, roll, pitch offsets, one uniform draw each (6 draws per object, always:
    an exact object still consumes its draws, so changing one object's bounds moves no
    other)."""
    return rng.uniform(np.asarray(b.low, dtype=float), np.asarray(b.high, dtype=float)).tolist()


def trial_index(track: Track, trial: int) -> int:
    """The trial whose draw is flown: `trial`, or 0 when the file re-seeds every episode."""
    return int(trial) if track.uncertainty.per_trial else 0


def draw_track(track: Track, seed: int, trial: int, attempt: int = 0) -> Track:
    """One draw of the true poses (not validated): gates in file order, then poles, then the
    start and the vehicle (their own generator, so the objects' draws do not depend on them)."""
    trial = trial_index(track, trial)
    rng = np.random.default_rng(
        np.random.SeedSequence([int(seed), int(trial), int(attempt), _STREAM])
    )
    u = track.uncertainty
    gates = []
    for i, g in enumerate(track.gates):
        dx, dy, dz, dyaw, droll, dpitch = _offset(rng, u.gate(i))
        c = g.center
        gates.append(
            replace(
                g,
                center=(c[0] + dx, c[1] + dy, c[2] + dz),
                yaw=g.yaw + dyaw,
                roll=g.roll + droll,
                pitch=g.pitch + dpitch,
            )
        )
    poles = []
    for j, o in enumerate(track.obstacles):
        dx, dy, dz, *_ = _offset(rng, u.obstacle(j))
        poles.append(Obstacle((o.pos[0] + dx, o.pos[1] + dy), o.radius, o.height + dz))
    vrng = np.random.default_rng(
        np.random.SeedSequence([int(seed), int(trial), int(attempt), _STREAM, 1])
    )
    dx, dy, dz, dyaw, droll, dpitch = _offset(vrng, u.start)
    v = u.vehicle
    mass = float(vrng.uniform(*v.mass))
    inertia = tuple(float(x) for x in vrng.uniform(v.inertia[0], v.inertia[1]))
    noise_seed = int(vrng.integers(0, 2**63 - 1))
    sx, sy, sz = track.start_pos
    conditions = FlightConditions(
        mass_offset=mass,
        inertia_offset=inertia,
        start_roll=droll,
        start_pitch=dpitch,
        noise_seed=noise_seed,
        **{k: getattr(v, k) for k in _AS_DECLARED},
    )
    return replace(
        track,
        gates=tuple(gates),
        obstacles=tuple(poles),
        start_pos=(sx + dx, sy + dy, sz + dz),
        start_yaw=track.start_yaw + dyaw,
        conditions=conditions,
    )


def true_track(track: Track, seed: int, trial: int, approach: float = DEFAULT_APPROACH) -> Track:
    """The true track of (seed, trial): the first valid draw (validated on the nominal world,
    the physical layout with the safety margin). `TrackError` when none of `MAX_ATTEMPTS` is."""
    from experiments.tracks.validate import validate_track

    if track.uncertainty.exact:
        return track
    problems: list[str] = []
    for attempt in range(MAX_ATTEMPTS):
        drawn = draw_track(track, seed, trial, attempt)
        problems = validate_track(drawn, approach, "nominal")
        if not problems:
            return drawn
    raise TrackError(
        f"{track.source or track.name}: no valid true track in {MAX_ATTEMPTS} "
        f"draws of seed {seed}, trial {trial} (last: {problems[0]})"
    )


def moved(nominal: Gate | Obstacle, true: Gate | Obstacle, tol: float = 1e-9) -> bool:
    """Does the true pose differ from the nominal one?"""
    if isinstance(nominal, Gate):
        return bool(
            np.max(np.abs(np.subtract(nominal.center, true.center))) > tol
            or abs(nominal.yaw - true.yaw) > tol
            or abs(nominal.roll - true.roll) > tol
            or abs(nominal.pitch - true.pitch) > tol
        )
    return bool(
        np.max(np.abs(np.subtract(nominal.pos, true.pos))) > tol
        or abs(nominal.height - true.height) > tol
    )


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (0, 1 for no trials)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)


def failure_cause(failure: str) -> str:
    """A failure's kind, for counting: 'missed gate 2', 'collided with pole 1', 'replan: ...'."""
    if not failure:
        return ""
    if failure.startswith("collided with"):
        return failure.split(" at t=")[0]
    if failure.startswith("missed gate"):
        return failure.split(" (")[0]
    if failure.startswith("replan:"):
        return failure.split(" (replan at")[0]
    return failure.split(" at t=")[0]


def trial_row(trial: int, result) -> dict:
    """One trial of a Monte-Carlo race as a plain row (the runs table's columns)."""
    f = result.flight
    replans = f.replans if f is not None else ()
    return {
        "trial": trial,
        "uncertainty": result.settings.uncertainty,
        "success": bool(result.success),
        "lap_time_s": f.lap_time_s if f is not None and result.success else None,
        "race_time_s": f.race_time_s if f is not None and result.success else None,
        "replans": len(replans),
        "max_replan_latency_s": max((r.latency_s for r in replans), default=None),
        "replan_latencies_s": [r.latency_s for r in replans],
        # replans that flew the racing line (time-optimal asked and made)
        "line_replans": sum(getattr(r, "method", "") == "time-optimal" for r in replans),
        # replans whose line took over after the wait (late for it, or polished after it)
        "later_lines": sum(getattr(r, "later_s", None) is not None for r in replans),
        "latency": result.settings.flight.latency,  # "measured", or the seconds flown
        "failure": result.failure,
        "failures": list(f.failures) if f is not None else [],
    }


def summarize(rows: list[dict]) -> dict:
    """Success rate with its 95 % Wilson interval, mean and median lap over successes, the
    failure causes and the replans' latencies."""
    n = len(rows)
    ok = [r for r in rows if r["success"]]
    laps = [r["lap_time_s"] for r in ok if r["lap_time_s"] is not None]
    races = [r["race_time_s"] for r in ok if r.get("race_time_s") is not None]
    lat = [x for r in rows for x in r.get("replan_latencies_s", [])]
    causes: dict[str, int] = {}
    for r in rows:
        if not r["success"]:
            c = failure_cause(r["failure"])
            causes[c] = causes.get(c, 0) + 1
    lo, hi = wilson(len(ok), n)
    return {
        "trials": n,
        "successes": len(ok),
        "success_rate": len(ok) / n if n else 0.0,
        "wilson_low": lo,
        "wilson_high": hi,
        "mean_lap_s": float(np.mean(laps)) if laps else None,
        "median_lap_s": float(np.median(laps)) if laps else None,
        "mean_race_time_s": float(np.mean(races)) if races else None,
        "median_race_time_s": float(np.median(races)) if races else None,
        "replans": len(lat),
        "line_replans": sum(r.get("line_replans", 0) for r in rows),
        "later_lines": sum(r.get("later_lines", 0) for r in rows),
        "median_replan_latency_s": float(np.median(lat)) if lat else None,
        "max_replan_latency_s": float(np.max(lat)) if lat else None,
        "failures": dict(sorted(causes.items(), key=lambda kv: -kv[1])),
    }


def summary_text(s: dict) -> list[str]:
    """The summary's lines, as `gateplan race --trials` prints them."""

    def sec(x):
        return "-" if x is None else f"{x:.3f} s"

    def ms(x):
        return "-" if x is None else f"{1e3 * x:.1f} ms"

    lines = [
        f"  success     {s['successes']}/{s['trials']} = {100 * s['success_rate']:.1f} % "
        f"(95 % Wilson {100 * s['wilson_low']:.1f}-{100 * s['wilson_high']:.1f} %)",
        f"  lap         mean {sec(s['mean_lap_s'])}, median {sec(s['median_lap_s'])} "
        "over successful trials",
        f"  race time   mean {sec(s.get('mean_race_time_s'))}, median "
        f"{sec(s.get('median_race_time_s'))} (from the ground, lsy's clock)",
        f"  replans     {s['replans']}, latency median {ms(s['median_replan_latency_s'])}, "
        f"max {ms(s['max_replan_latency_s'])}"
        + (f", {s['line_replans']} with the racing line" if s.get("line_replans") else "")
        + (f", {s['later_lines']} lines taken after the wait" if s.get("later_lines") else ""),
    ]
    for cause, count in s["failures"].items():
        lines.append(f"  failed      {count} x {cause}")
    return lines


def below_min_success(runs, min_success: float) -> str:
    """The one line saying which trial set of a sweep's runs table (pandas) has the lowest
    success rate below `min_success`, or "" when none does. A trial set is the runs of one
    track, planner, policy and trajectory method over every seed and trial."""
    if runs is None or not len(runs) or "trial" not in runs or runs["trial"].isna().all():
        return ""
    df = runs[runs["trial"].notna()]
    keys = [k for k in ("track", "label", "uncertainty", "trajectory") if k in df]
    rates = df.groupby(keys, dropna=False)["success"].agg(["mean", "sum", "count"])
    worst = rates.sort_values("mean").iloc[0]
    if worst["mean"] >= min_success:
        return ""
    name = ", ".join(str(v) for v in np.atleast_1d(rates.sort_values("mean").index[0]))
    return (
        f"success {int(worst['sum'])}/{int(worst['count'])} = {100 * worst['mean']:.1f} % "
        f"({name}) is below min_success {100 * min_success:g} %"
    )
