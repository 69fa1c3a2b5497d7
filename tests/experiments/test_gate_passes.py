"""The flight's gate passes follow collision's order-prefix rule, with the time and offset of each
crossing (moved from tests/collision/test_gates.py: the detector is the flight's)."""

from __future__ import annotations

import numpy as np

from experiments.flight.detect import gate_passes
from tests.collision.test_gates import _track


def test_gate_passes_time_and_offset_each_crossing_in_order():
    path = np.array([[0.0, 0, 1], [2.0, 0, 1], [4.0, 0, 1]])  # through 1, then 2 along +n
    passes = gate_passes(path, np.array([0.0, 1.0, 2.0]), _track())
    assert [(p.gate_id, p.time_s, p.offset_m) for p in passes] == [(1, 0.5, 0.0), (2, 1.5, 0.0)]
    assert [p.gate_id for p in gate_passes(path, np.array([0.0, 1.0, 2.0]), _track((2, 1)))] == [2]
