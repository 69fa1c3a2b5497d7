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
