"""True tracks drawn per trial, and the statistics of many trials.

Trial k of seed s flies a true track drawn from the track's `Uncertainty` by a generator seeded
with (s, k, attempt) alone: never by the planner's generator, so every planner and every policy
flies the same true tracks for the same (seed, trial). A draw that is not a valid track (a gate
moved into a pole, an approach point out of the arena, ...) is redrawn with the next attempt,
so the redraws are deterministic too.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from collision.gates import DEFAULT_APPROACH
from collision.track import Gate, Obstacle, PoseBounds, Track
from planners.errors import TrackError

MAX_ATTEMPTS = 100  # draws of one trial before the track's bounds are declared unflyable
_STREAM = 0x7472  # separates the trial generator's entropy from any other use of the seed


def _offset(rng: np.random.Generator, b: PoseBounds) -> np.ndarray:
    """x, y, z, yaw offsets, one uniform draw each (4 draws per object, always: an exact
    object still consumes its draws, so changing one object's bounds moves no other)."""
    return rng.uniform(np.asarray(b.low, dtype=float), np.asarray(b.high, dtype=float)).tolist()


def draw_track(track: Track, seed: int, trial: int, attempt: int = 0) -> Track:
    """One draw of the true poses (not validated): gates in file order, then poles."""
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), int(trial), int(attempt),
                                                        _STREAM]))
    u = track.uncertainty
    gates = []
    for i, g in enumerate(track.gates):
        dx, dy, dz, dyaw = _offset(rng, u.gate(i))
        c = g.center
        gates.append(replace(g, center=(c[0] + dx, c[1] + dy, c[2] + dz), yaw=g.yaw + dyaw))
    poles = []
    for j, o in enumerate(track.obstacles):
        dx, dy, dz, _ = _offset(rng, u.obstacle(j))
        poles.append(Obstacle((o.pos[0] + dx, o.pos[1] + dy), o.radius, o.height + dz))
    return replace(track, gates=tuple(gates), obstacles=tuple(poles))


def true_track(track: Track, seed: int, trial: int,
               approach: float = DEFAULT_APPROACH) -> Track:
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
    raise TrackError(f"{track.source or track.name}: no valid true track in {MAX_ATTEMPTS} "
                     f"draws of seed {seed}, trial {trial} (last: {problems[0]})")


def moved(nominal: Gate | Obstacle, true: Gate | Obstacle, tol: float = 1e-9) -> bool:
    """Does the true pose differ from the nominal one?"""
    if isinstance(nominal, Gate):
        return bool(np.max(np.abs(np.subtract(nominal.center, true.center))) > tol
                    or abs(nominal.yaw - true.yaw) > tol)
    return bool(np.max(np.abs(np.subtract(nominal.pos, true.pos))) > tol
                or abs(nominal.height - true.height) > tol)


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The 95 % Wilson score interval of a success rate (0, 1 for no trials)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return max(0.0, mid - half), min(1.0, mid + half)
