"""The race's legs: takeoff to the first gate, gate to gate, last gate to the goal.

Where a leg meets a gate (approach points, which side is the entry) is a gate fact and lives in
`collision.gates`; the names are re-exported here for the planners.
"""

from __future__ import annotations

import numpy as np

from collision.gates import DEFAULT_APPROACH, approach_points, gate_passage

__all__ = ["DEFAULT_APPROACH", "approach_points", "gate_passage", "race_legs"]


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
