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


def _brute_force(rf, wp, lim, off, rng, pair):
    """The least total of `pair` (a segment's cost) over every combination of the two gates'
    velocity samples (start and goal at rest), and the two grids."""
    grids = [rf.samples(k, wp, lim, off, rng) for k in (1, 2)]
    pos = [rf.position(k, wp, off) for k in range(4)]
    zero = np.zeros(3)
    best = min(
        pair(0, pos[0], zero, pos[1], a, wp, lim)
        + pair(1, pos[1], a, pos[2], b, wp, lim)
        + pair(2, pos[2], b, pos[3], zero, wp, lim)
        for a in grids[0]
        for b in grids[1]
    )
    return best, grids


def test_the_graph_search_finds_the_fastest_chain_of_its_grid():
    """One round of the dynamic programme equals the brute force over every combination of the
    two gates' 27 velocity samples."""
    rf, wp, lim, rng = two_gates()
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    cost, pick = rf.chain(wp, lim, off, vel, rng)
    best, grids = _brute_force(rf, wp, lim, off, rng, rf._pair_time)
    assert np.isfinite(cost) and abs(cost - best) < 1e-12
    assert np.array_equal(vel[1], grids[0][pick[1]]) and np.array_equal(vel[2], grids[1][pick[2]])


def test_a_pairs_floor_is_never_above_its_time():
    """`_pair_floor` (each axis alone with the whole a_max and the speed cap) bounds
    `_pair_time` from below for any pair of ends, a capped segment's and a free end's too,
    so the search may skip the pairs whose floor cannot beat its best: nothing it could take
    is skipped."""
    rf, wp, lim, _ = two_gates(vcap=[np.inf, 2.5, np.inf])
    free = wp._replace(kind=np.array([rf.KIND_START, rf.KIND_GATE, rf.KIND_GATE, rf.KIND_FREE]))
    rng = np.random.default_rng(1)
    tight = 0
    for _ in range(4000):
        j = int(rng.integers(3))
        v0, v1 = (rng.uniform(-1, 1, 3) for _ in range(2))
        v0 *= rng.uniform(0, 2.5) / np.linalg.norm(v0)
        v1 *= rng.uniform(0, 2.5) / np.linalg.norm(v1)
        for w in (wp, free):
            p0, p1 = w.pos[j], w.pos[j + 1]
            t = rf._pair_time(j, p0, v0, p1, v1, w, lim)
            f = rf._pair_floor(j, p0, v0, p1, v1, w, lim)
            assert f <= t * (1 + 1e-12)
            tight += np.isfinite(t) and f > 0.9 * t
    assert tight > 100  # and it is near the time often: a floor of 0 would pass the rest


def _every_pair(rf, k, b, cost, grid, count, pos, wp, lim):
    """A sample's (cost, parent) as the search's rule says it, by brute force: every
    predecessor's cost plus its pair's time, tried in the order numba's argsort gives (its
    pick among equal times), the first that `_pair_clear` passes; none before the cheapest
    plus HIT: that one, HIT more."""
    from numba import njit

    j = k - 1
    trial = np.array([
        cost[j, a] + rf._pair_time(j, pos[j], grid[j, a], pos[k], grid[k, b], wp, lim)
        if np.isfinite(cost[j, a]) else np.inf
        for a in range(count[j])
    ])  # fmt: skip
    order = njit(lambda x: np.argsort(x))(trial)
    best, arg = np.inf, int(order[0])
    if np.isfinite(trial[arg]):
        best = trial[arg] + rf.HIT
    for a in order:
        if not np.isfinite(trial[a]) or trial[a] >= best:
            break
        if rf._pair_clear(j, pos[j], grid[j, a], pos[k], grid[k, b], wp, lim):
            return trial[a], int(a)
    return best, arg


_BOX = (np.array([2.25, 0.05, 1.0]), np.eye(3), np.array([0.05, 0.05, 0.3]))  # between the gates


def _step_problem(check: bool):
    """Gate 1's and gate 2's grids of `two_gates` (a box between them if `check`), random
    costs at gate 1 (one sample unreached): what one step of the search sees."""
    rf, wp, lim, rng = two_gates(check=check, box=_BOX if check else None)
    off = np.zeros((4, 2))
    grid = np.full((4, 27, 3), np.nan)
    grid[0, 0] = 0.0
    grid[1], grid[2] = (rf.samples(k, wp, lim, off, rng) for k in (1, 2))
    pos = np.array([rf.position(k, wp, off) for k in range(4)])
    count = np.array([1, 27, 27, 1])
    cost = np.full((4, 27), np.inf)
    cost[1] = np.random.default_rng(2).uniform(0.0, 0.2, 27)
    cost[1, 5] = np.inf  # a sample no chain reaches
    return rf, wp, lim, grid, count, pos, cost


def _repeats(rf, grid, count):
    rep = np.empty(grid.shape[:2], dtype=np.int64)
    rf._repeats(grid, count, rep)
    return rep


def test_each_sample_takes_its_cheapest_predecessor_as_trying_every_pair_does():
    """The search's step per sample over an unchecked segment (`_cheapest`: the floors skip
    pairs, a repeated sample's time is its original's) gives what trying every pair in cost
    order gives: the least cost, and among equal ones (a sample repeated, as clipped speeds
    repeat them) the same pick, so the chain is the same bit for bit."""
    rf, wp, lim, grid, count, pos, cost = _step_problem(check=False)
    scratch, exact = np.empty(27), np.empty(27)
    for ties in (False, True):
        if ties:  # every sample repeated once: each pair's time has an equal
            grid[1, 14:] = grid[1, :13]
            cost[1, 14:] = cost[1, :13]
        rep = _repeats(rf, grid, count)
        assert (rep[1, 14:] != np.arange(14, 27)).all() == ties
        picks = set()
        for b in range(27):
            got = rf._cheapest(2, b, cost, grid, count, pos, wp, lim, scratch, rep, exact)
            assert got == _every_pair(rf, 2, b, cost, grid, count, pos, wp, lim)
            picks.add(got[1])
        assert len(picks) > 1
    cost[1] = np.inf  # nothing reached: no cost, as every pair says
    assert rf._cheapest(2, 0, cost, grid, count, pos, wp, lim, scratch, rep, exact) == (
        _every_pair(rf, 2, 0, cost, grid, count, pos, wp, lim)
    )


def test_a_checked_step_takes_the_cheapest_clear_pair_as_trying_every_pair_does():
    """Over a checked segment (`_cheapest_clear`: a repeated sample's time and test are its
    original's, its boxes kept from its time) the pick is the every-pair rule's, bit for bit:
    the cheapest clear pair, among equal times the sort's first; and a repeated sample of the
    grid being reached takes its original's cost and parent in `chain`."""
    rf, wp, lim, grid, count, pos, cost = _step_problem(check=True)
    scratch, boxes = np.empty(27), np.empty((27, 7))
    hit = np.zeros(27, dtype=np.bool_)
    grid[1, 14:] = grid[1, :13]
    cost[1, 14:] = cost[1, :13]
    grid[2, 20:] = grid[2, 3:10]
    rep = _repeats(rf, grid, count)
    went_round = 0
    for b in range(27):
        got = rf._cheapest_clear(2, b, cost, grid, count, pos, wp, lim, scratch, rep, boxes, hit)
        want = _every_pair(rf, 2, b, cost, grid, count, pos, wp, lim)
        assert got == want
        times = [
            rf._pair_time(1, pos[1], grid[1, a], pos[2], grid[2, b], wp, lim) for a in range(27)
        ]
        cheapest = min(cost[1] + np.array(times))
        went_round += got[0] > cheapest  # the cheapest pair met the box
        if rep[2, b] != b:
            assert got == rf._cheapest_clear(2, rep[2, b], cost, grid, count, pos, wp, lim,
                                             scratch, rep, boxes, hit)  # fmt: skip
    assert went_round > 3
    # the whole search with every speed clipped (repeats everywhere) is the brute force's
    rf, wp, lim, rng = two_gates(check=True, box=_BOX, vcap=[4.0, 1.0, 4.0])
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    total, pick = rf.chain(wp, lim, off, vel, rng)
    best, g = _brute_force(rf, wp, lim, off, rng, rf._pair_cost)
    assert len({tuple(v) for v in g[1]}) < 27  # the cap repeats samples
    assert abs(total - best) < 1e-12


def test_rounds_only_improve_and_a_checked_segment_goes_round_a_part():
    rf, wp, lim, rng = two_gates()
    one = rf.search(wp, lim, np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    many = rf.search(wp, lim._replace(rounds=12), np.zeros((4, 2)), np.zeros((4, 3)), rng.copy())
    assert many < one
    # a box on the straight run from the first gate to the second: the free search goes
    # through it, the checked one round it: its segment misses the box
    box = _BOX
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
    from planners.motion.racing_checks import _grown_geometry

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


def _fly_phases(p0, v0, ph, T):
    """End position and velocity of per-axis phases (3, 5) over T, and the phases' accelerations."""
    from planners.motion.racing_fast import phase_position

    p = np.array([phase_position(p0[i], v0[i], ph[i], T) for i in range(3)])
    v = v0 + ph[:, 0] * ph[:, 1] + ph[:, 3] * ph[:, 4]
    return p, v, v0 + ph[:, 0] * ph[:, 1]


def _in_vehicle_set(a, a_max, thrust, tan_tilt, tol=1e-6):
    up = a + [0, 0, 9.81]
    return (
        np.linalg.norm(a) <= a_max * (1 + tol)
        and np.linalg.norm(up) <= thrust * (1 + tol)
        and np.linalg.norm(up[:2]) <= tan_tilt * up[2] * (1 + tol) + 1e-12
    )


def test_the_vector_profile_reaches_the_end_state_inside_the_vehicle_set_no_slower():
    """The two-phase vector profile (common switch times, one acceleration per phase) flies
    from state to state in its duration, every phase inside the vehicle's accelerations and the
    coast within the speed limit; never slower than the per-axis box, and faster on turns
    (the box gives each axis a share, the vector the whole set)."""
    from planners.motion import racing_fast as rf

    thrust, tilt = 18.0, np.tan(np.radians(50))
    lim = rf.Limits(8.0, 4.0, thrust, tilt, 0.3, 3, 1, 3, 0.04)
    rng = np.random.default_rng(1)
    faster = 0
    for _ in range(150):
        p0, p1 = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        v0, v1 = rng.uniform(-1.5, 1.5, 3), rng.uniform(-1.5, 1.5, 3)
        T_box = rf.segment(p0, v0, p1, v1, False, lim, np.inf)[0]
        if not np.isfinite(T_box):
            continue
        T, f1, fc = rf.vector_segment(p0, v0, p1, v1, T_box, 4.0, lim)
        if not np.isfinite(T):
            continue
        assert T <= T_box
        faster += T < 0.99 * T_box
        ok, ph = rf.vector_phases(p0, v0, p1, v1, T, f1, fc, 4.0, lim)
        assert ok and np.allclose(ph[:, 1], ph[0, 1]) and np.allclose(ph[:, 2], ph[0, 2])
        assert np.allclose(ph[:, 1] + ph[:, 2] + ph[:, 4], T) and ph[:, [1, 2, 4]].min() >= 0
        p, v, vc = _fly_phases(p0, v0, ph, T)
        assert np.allclose(p, p1, atol=1e-9) and np.allclose(v, v1, atol=1e-9)
        assert np.linalg.norm(vc) <= 4.0 * (1 + 1e-9)
        for a in (ph[:, 0], ph[:, 3]):
            assert _in_vehicle_set(a, 8.0, thrust, tilt)
    assert faster > 30
    # a right-angle turn at speed: the box splits the set between x and y, the vector does not
    v0, v1 = np.array([2.0, 0, 0]), np.array([0, 2.0, 0])
    p0, p1 = np.zeros(3), np.array([0.5, 0.5, 0.0])
    T_box = rf.segment(p0, v0, p1, v1, False, lim, np.inf)[0]
    assert rf.vector_segment(p0, v0, p1, v1, T_box, 4.0, lim)[0] < 0.97 * T_box


def _searched_two_gates():
    """The two-gate problem searched (6 rounds) and its profiles: (rf, wp, lim, off, profiles)."""
    rf, wp, lim, rng = two_gates(rounds=6)
    off, vel = np.zeros((4, 2)), np.zeros((4, 3))
    rf.search(wp, lim, off, vel, rng)
    return rf, wp, lim, off, rf.profiles(wp, lim, off, vel)


def _assert_joins_the_states(P, V, T, ph):
    """Every segment's phases fly from its start state to its end state in its duration."""
    for j in range(len(T)):
        p, v, _ = _fly_phases(P[j], V[j], ph[j], T[j])
        assert np.allclose(p, P[j + 1], atol=1e-9) and np.allclose(v, V[j + 1], atol=1e-9)


def test_retiming_keeps_the_waypoint_states_and_the_box_where_the_vector_meets_a_part():
    """`retime`: every segment no longer, the same waypoint states; a segment whose box
    profile misses a part keeps missing it (the vector profile is kept only if it does)."""
    rf, wp, lim, off, (P, V, T, ph, ok) = _searched_two_gates()
    use = np.ones(3, dtype=np.bool_)
    T2, ph2, changed = rf.retime(wp, lim, P, V, T, ph, use)
    assert ok and changed.any() and np.all(T2 <= T) and T2.sum() < T.sum()
    _assert_joins_the_states(P, V, T2, ph2)
    assert np.array_equal(rf.retime(wp, lim, P, V, T, ph, ~use)[0], T)  # none allowed: none
    # a box just off the box profile's path of segment 1, in the vector profile's way
    j = int(np.argmax(np.where(changed, T - T2, -1.0)))
    t = np.linspace(0, T2[j], 60)
    vec = np.array(
        [[rf.phase_position(P[j, i], V[j, i], ph2[j, i], s) for i in range(3)] for s in t]
    )
    box = np.array(
        [[rf.phase_position(P[j, i], V[j, i], ph[j, i], s) for i in range(3)] for s in t]
    )
    k = int(np.argmax(np.linalg.norm(vec - box, axis=1)))
    from collision import kernel
    from collision.shapes import BoxPart

    t = np.linspace(0, T[j], 400)
    box = np.array(
        [[rf.phase_position(P[j, i], V[j, i], ph[j, i], s) for i in range(3)] for s in t]
    )
    half = 0.4 * np.linalg.norm(box - vec[k], axis=1).min() / np.sqrt(3)  # its corners too
    part = BoxPart("box", vec[k], np.eye(3), np.full(3, half))
    geo = kernel.geometry([part], [], np.full(3, -5.0), np.full(3, 5.0))
    blocked = wp._replace(geo_frame=geo[0], geo_params=geo[1])
    assert rf.phases_clear(P[j], V[j], ph[j], T[j], blocked, lim)
    T3, ph3, changed3 = rf.retime(blocked, lim, P, V, T, ph, use)
    assert not changed3[j] and T3[j] == T[j] and np.array_equal(ph3[j], ph[j])


def test_the_vector_descent_only_shortens_and_keeps_the_gates_limits():
    rf, wp, lim, off, (P, V, T, ph, _) = _searched_two_gates()
    use = np.ones(3, dtype=np.bool_)
    T, ph, _ = rf.retime(wp, lim, P, V, T, ph, use)
    P2, V2, T2, ph2, off2 = rf.vector_descent(wp, lim, off, P, V, T, ph, use, 8)
    assert T2.sum() < T.sum() - 1e-3  # the box search's velocities are not the vector's best
    assert np.abs(off2).max() <= 0.05 + 1e-12 and np.array_equal(V2[[0, 3]], V[[0, 3]])
    assert np.all(V2[1:3, 0] >= lim.vmin) and np.linalg.norm(V2, axis=1).max() < lim.v_max
    _assert_joins_the_states(P2, V2, T2, ph2)
    again = rf.vector_descent(wp, lim, off, P, V, T, ph, use, 8)
    assert all(np.array_equal(a, b) for a, b in zip(again, (P2, V2, T2, ph2, off2), strict=True))


def test_a_descent_step_that_does_not_pay_leaves_the_point_where_the_line_has_it():
    """A second vector pass starts from a line whose crossings the first one moved: a tried
    step of a crossing that does not pay puts the point back where the line has it (not
    where its offsets say), so every segment still joins its states."""
    rf, wp, lim, off, (P, V, T, ph, _) = _searched_two_gates()
    use = np.ones(3, dtype=np.bool_)
    T, ph, _ = rf.retime(wp, lim, P, V, T, ph, use)
    moved = np.clip(off + np.array([[0.0, 0.0], [0.02, -0.02], [-0.02, 0.02], [0.0, 0.0]]),
                    -0.05, 0.05)  # fmt: skip
    P2, V2, T2, ph2, _ = rf.vector_descent(wp, lim, moved, P, V, T, ph, use, 8)
    _assert_joins_the_states(P2, V2, T2, ph2)
