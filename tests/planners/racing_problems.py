"""The small compiled racing-line problem the kernel tests share."""

from __future__ import annotations

import numpy as np


def two_gates(check: bool = False, box=None, vcap=None, rounds: int = 1):
    """Start at rest, two gates along x (normal +x, 5 cm windows, no frame depth), goal at rest;
    `check`: the search keeps the segments clear of `box` (centre, axes, half); `vcap`: each
    segment's speed cap. Returns (racing_fast, waypoints, limits, grid ranges)."""
    from collision import kernel
    from collision.shapes import BoxPart
    from planners.motion import racing_fast as rf

    n = 4
    frame = np.tile(np.eye(3)[[1, 0, 2]], (n, 1, 1))  # rows u = y, d = x, w = z
    boxes = [] if box is None else [BoxPart("box", *box)]
    geo = kernel.geometry(boxes, [], np.full(3, -5.0), np.full(3, 5.0))
    wp = rf.Waypoints(
        np.array([rf.KIND_START, rf.KIND_GATE, rf.KIND_GATE, rf.KIND_END]),
        np.array([[0.0, 0, 1], [1.5, 0.3, 1], [3.0, -0.2, 1], [4.0, 0, 1]]),
        frame,
        np.ones(n),
        np.array([0.0, 0.05, 0.05, 0.0]),
        np.zeros(n),
        np.zeros((n, 3)),
        np.ones(n - 1),
        np.full(n - 1, check),
        *geo,
        np.full(n - 1, np.inf) if vcap is None else np.asarray(vcap, dtype=float),
    )
    lim = rf.Limits(8.0, 4.0, 0.0, 0.0, 0.3, 3, rounds, 3, 0.04)
    rng = np.array([[[0.3, 3.996], [-0.6, 0.6], [-0.6, 0.6]]] * n)
    return rf, wp, lim, rng
