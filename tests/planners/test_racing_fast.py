"""The compiled point-mass profiles: exact end states, exact re-timed durations, and the
durations no profile can take (the gaps the segment times jump over)."""

from __future__ import annotations

import numpy as np

from planners.motion.racing_fast import axis_gap, axis_min, axis_sync, box_scale
from tests.planners.racing_problems import two_gates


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


def test_the_graph_search_finds_the_fastest_chain_of_its_grid():
    """One round of the dynamic programme equals the brute force over every combination of the
    two gates' 27 velocity samples."""
    rf, wp, lim, rng = two_gates()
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
    rf, wp, lim, rng = two_gates()
    one = rf.search(wp, lim, np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    many = rf.search(wp, lim._replace(rounds=12), np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    assert many < one
    # a box on the straight run from the first gate to the second: the free search goes
    # through it, the checked one round it: its segment misses the box
    box = (np.array([2.25, 0.05, 1.0]), np.eye(3), np.array([0.05, 0.05, 0.3]))
    rf, wp, lim, rng = two_gates(check=False, box=box)
    lim = lim._replace(rounds=12)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    rf.search(wp, lim, off, vel, rng.copy())
    p = [rf.position(k, wp, off) for k in range(4)]
    assert not rf._pair_clear(
        1, p[1], vel[1], p[2], vel[2], wp._replace(check=np.ones(3, bool)), lim
    )
    rf, wp, lim, rng = two_gates(check=True, box=box)
    lim = lim._replace(rounds=12)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    kept = rf.search(wp, lim, off, vel, rng.copy())
    p = [rf.position(k, wp, off) for k in range(4)]
    assert kept < rf.HIT and rf._pair_clear(1, p[1], vel[1], p[2], vel[2], wp, lim)


def _clear_by_pieces(p0, v0, p1, v1, T, alpha, beta, wp, lim) -> bool:
    """`segment_clear` as it was: every sample's piece through `segment_hits` (all parts)."""
    from collision import kernel
    from planners.motion import racing_fast as rf

    ph = []
    for i in range(3):
        r = rf.axis_sync(p1[i] - p0[i], v0[i], v1[i], alpha[i], beta[i], T)
        if not r[0]:
            return True
        ph.append(np.array(r[1:]))
    steps = max(2, int(np.ceil(T * lim.v_max / lim.check_step)))
    pts = [
        [rf.phase_position(p0[i], v0[i], ph[i], T * q / steps) for i in range(3)]
        for q in range(steps + 1)
    ]
    pts[0] = list(p0)
    geo = (wp.geo_frame, wp.geo_params)
    return not any(kernel.segment_hits(*a, *b, geo) for a, b in zip(pts[:-1], pts[1:], strict=True))


def test_a_checked_segment_is_judged_as_by_every_piece_against_every_part():
    """The search's check culls the parts once per segment (its box) and tests its pieces
    against those alone: the same answer as each piece against the whole kernel, for segments
    among forest's trees and gates, near the arena's walls and outside it."""
    from collision.world import World
    from experiments.tracks import load_track
    from planners.motion import racing_fast as rf
    from planners.motion.racing_line import _grown_geometry

    world = World.from_track(load_track("forest"))
    _, wp, lim, _ = two_gates()
    frame, params = _grown_geometry(world, 0.02)
    wp = wp._replace(geo_frame=frame, geo_params=params)
    rng = np.random.default_rng(3)
    low, high = np.asarray(world.arena_low), np.asarray(world.arena_high)
    seen = {True: 0, False: 0}
    outside = 0
    for _ in range(1500):
        p0 = rng.uniform(low - 0.2, high + 0.2)
        p1 = p0 + rng.uniform(-1.5, 1.5, 3)
        v0, v1 = rng.uniform(-2.5, 2.5, (2, 3))
        T, alpha, beta = rf.segment(p0, v0, p1, v1, False, lim, np.inf)
        if not np.isfinite(T):
            continue
        got = rf.segment_clear(p0, v0, p1, v1, T, alpha, beta, wp, lim)
        assert got == _clear_by_pieces(p0, v0, p1, v1, T, alpha, beta, wp, lim)
        seen[bool(got)] += 1
        outside += bool(np.any(p0 < low) or np.any(p0 > high))
    assert min(seen.values()) > 100 and outside > 50
