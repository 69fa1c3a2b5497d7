"""The compiled point-mass profiles: exact end states, exact re-timed durations, and the
durations no profile can take (the gaps the segment times jump over)."""

from __future__ import annotations

import numpy as np

from planners.motion.racing_fast import axis_gap, axis_min, axis_sync, box_scale


def _fly(v0, a1, t1, tc, a2, t2):
    x = v0 * t1 + 0.5 * a1 * t1**2
    v = v0 + a1 * t1
    peak = abs(v)
    x += v * tc + v * t2 + 0.5 * a2 * t2**2
    return x, v + a2 * t2, peak


def test_profiles_reach_the_end_state_within_the_limits():
    rng = np.random.default_rng(0)
    gaps = 0
    for _ in range(3000):
        A, V = rng.uniform(0.5, 8), rng.uniform(0.5, 4)
        v0, v1 = rng.uniform(-V, V, 2)
        dx = rng.uniform(-3, 3)
        T, a1, t1, tc, a2, t2 = axis_min(dx, v0, v1, A, V)
        x, v, peak = _fly(v0, a1, t1, tc, a2, t2)
        assert abs(x - dx) < 1e-6 and abs(v - v1) < 1e-6 and peak <= V + 1e-9
        assert max(abs(a1), abs(a2)) <= A * (1 + 1e-12) and abs(t1 + tc + t2 - T) < 1e-12
        Ts = T * rng.uniform(1, 4)
        lo, hi = axis_gap(dx, v0, v1, A, V)
        ok, a1, t1, tc, a2, t2 = axis_sync(dx, v0, v1, A, V, Ts)
        assert ok == (not lo < Ts < hi)  # exactly the gap is out of reach
        gaps += lo < Ts < hi
        if ok:
            x, v, peak = _fly(v0, a1, t1, tc, a2, t2)
            assert abs(x - dx) < 1e-5 and abs(v - v1) < 1e-6 and peak <= V * (1 + 1e-6)
            assert abs(t1 + tc + t2 - Ts) < 1e-9 and min(t1, tc, t2) >= 0
            assert max(abs(a1), abs(a2)) <= A * (1 + 1e-9)
    assert gaps > 10  # the gaps are real, and met


def test_the_acceleration_box_fits_the_vehicle():
    g, thrust, tilt = 9.81, 18.0, np.tan(np.radians(50))
    for w in ([1, 0, 0], [0.6, 0.8, 0], [0.5, 0.5, 0.707], [0.1, 0.1, 0.99]):
        w = np.asarray(w, float) / np.linalg.norm(w)
        s = box_scale(*w, 8.0, thrust, tilt)
        assert 0 < s <= 8.0 + 1e-12
        for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            a = s * w * corner
            t = a + [0, 0, g]
            assert np.linalg.norm(a) <= 8 + 1e-9 and np.linalg.norm(t) <= thrust + 1e-9
            assert np.linalg.norm(t[:2]) <= tilt * t[2] + 1e-9


def _problem(check: bool = False, box=None):
    """Start at rest, two gates along x (normal +x, 5 cm windows, no frame depth), goal at rest."""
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
        np.full(n - 1, np.inf),
    )
    lim = rf.Limits(8.0, 4.0, 0.0, 0.0, 0.3, 3, 1, 3, 0.04)
    rng = np.array([[[0.3, 3.996], [-0.6, 0.6], [-0.6, 0.6]]] * n)
    return rf, wp, lim, rng


def test_the_graph_search_finds_the_fastest_chain_of_its_grid():
    """One round of the dynamic programme equals the brute force over every combination of the
    two gates' 27 velocity samples."""
    rf, wp, lim, rng = _problem()
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    cost, pick = rf.chain(wp, lim, off, vel, rng)
    grids = [rf.samples(k, wp, lim, off, rng) for k in (1, 2)]
    pos = [rf.position(k, wp, off) for k in range(4)]
    zero = np.zeros(3)
    best = min(
        rf._pair_time(0, pos[0], zero, pos[1], a, wp, lim)
        + rf._pair_time(1, pos[1], a, pos[2], b, wp, lim)
        + rf._pair_time(2, pos[2], b, pos[3], zero, wp, lim)
        for a in grids[0]
        for b in grids[1]
    )
    assert np.isfinite(cost) and abs(cost - best) < 1e-12
    assert np.array_equal(vel[1], grids[0][pick[1]]) and np.array_equal(vel[2], grids[1][pick[2]])


def test_rounds_only_improve_and_a_checked_segment_goes_round_a_part():
    rf, wp, lim, rng = _problem()
    one = rf.search(wp, lim, np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    many = rf.search(wp, lim._replace(rounds=12), np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    assert many < one
    # a box on the straight run from the first gate to the second: the free search goes
    # through it, the checked one round it: its segment misses the box
    box = (np.array([2.25, 0.05, 1.0]), np.eye(3), np.array([0.05, 0.05, 0.3]))
    rf, wp, lim, rng = _problem(check=False, box=box)
    lim = lim._replace(rounds=12)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    rf.search(wp, lim, off, vel, rng.copy())
    p = [rf.position(k, wp, off) for k in range(4)]
    assert not rf._pair_clear(
        1, p[1], vel[1], p[2], vel[2], wp._replace(check=np.ones(3, bool)), lim
    )
    rf, wp, lim, rng = _problem(check=True, box=box)
    lim = lim._replace(rounds=12)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    kept = rf.search(wp, lim, off, vel, rng.copy())
    p = [rf.position(k, wp, off) for k in range(4)]
    assert kept < rf.HIT and rf._pair_clear(1, p[1], vel[1], p[2], vel[2], wp, lim)
