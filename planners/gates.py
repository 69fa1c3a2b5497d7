"""Approach points: where a leg meets a gate, the one place they are computed."""

from __future__ import annotations

import numpy as np

from collision.track import Gate

DEFAULT_APPROACH = 0.3  # metres from the gate centre along its normal (the seed's value)


def approach_points(
    gate: Gate, distance: float = DEFAULT_APPROACH
) -> tuple[np.ndarray, np.ndarray]:
    """(before, after): the points at -distance and +distance along the gate normal."""
    c = np.asarray(gate.center, dtype=float)
    n = gate.normal
    return c - distance * n, c + distance * n


def gate_passage(
    gate: Gate, current: np.ndarray, distance: float = DEFAULT_APPROACH
) -> tuple[np.ndarray, np.ndarray]:
    """(entry, exit) for a pass through `gate` coming from `current`.

    The entry is the approach point nearer `current` (always the -n one for a one-way gate,
    so the pass goes along +n); the exit is the other one. A tie goes to the -n side.
    """
    before, after = approach_points(gate, distance)
    if gate.one_way:
        return before, after
    p = np.asarray(current, dtype=float)
    if np.linalg.norm(after - p) < np.linalg.norm(before - p):
        return after, before
    return before, after


def race_legs(track, distance: float = DEFAULT_APPROACH) -> list:
    """The seed's decomposition: takeoff -> entry of the first gate, exit -> next entry, ...,
    last exit -> goal (when the track has one). Repeats in `order` are legs like any other."""
    from planners.problem import Leg

    legs = []
    current = np.asarray(track.takeoff_point, dtype=float)
    label = "takeoff"
    for gate_id in track.order:
        entry, exit_ = gate_passage(track.gate(gate_id), current, distance)
        legs.append(Leg(len(legs), label, f"gate {gate_id}", current, entry))
        current, label = exit_, f"gate {gate_id}"
    if track.goal is not None:
        legs.append(Leg(len(legs), label, "goal", current, np.asarray(track.goal, dtype=float)))
    return legs
