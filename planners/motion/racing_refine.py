"""The refined racing line (`--refine`): the CasADi / IPOPT multiple-shooting solve, offline.

Started from the compiled line (`planners.motion.racing_line`), it is the reference the fast line is
measured against (seconds to minutes of CPU). What follows is its original description.

The racing line: the minimum-time trajectory through the gates, shape and timing together.

Our spline is time-optimal for its path, but the path is the shortest one, straight through every
gate between approach points, and the spline must slow for the tight turns there. The racing line
drops the approach points: it starts from the takeoff hover like the spline, keeps the plan's
homotopy (which side of each pole, by the halfspaces of `planners.motion.corridor` around the plan's
own trajectory), and lets a jerk-limited point mass find the fastest line through the gates in
order (`planners.motion.racing_nlp`, multiple shooting in CasADi / IPOPT). Rounds re-linearise the
halfspaces at each solution until the lap stops improving; then the dense line is checked with
the analytic checker (`World.segments_collide` on samples at most 1 cm apart), and where it cuts
a corner between nodes the margin of the nodes around it grows and the round is solved again;
if that does not free it, `PlanningError` says where.

The same program with a pure point mass (|v| <= v_max, |a| <= a_max, no jerk or thrust limit)
gives the lower bound a lap under these limits can reach; the info record carries both.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PPoly

from collision.gates import free_opening, gate_inflation, gates_passed
from collision.world import World
from planners.errors import PlanningError
from planners.motion.corridor import halfspaces
from planners.motion.curve import Trajectory
from planners.motion.racing_nlp import (
    GRAVITY,
    GateConstraint,
    Outcome,
    Problem,
    State,
    gate_nodes,
    solve_round,
)
from planners.motion.racing_trajectory import as_trajectory
from planners.motion.racing_types import METHOD, RacingInfo, RacingOptions
from planners.motion.settings import A_MAX, V_MAX
from planners.motion.spline import PathCurve, Piece

CHECK_SPACING = 0.01  # m: dense samples at most this far apart (at v_max)
LIMIT_TOLERANCE = 1e-3  # relative: what the dense check lets a limit exceed (solver tolerance)


@dataclass(frozen=True)
class Line:
    """A solved program: node states, step counts, and how the solve went."""

    model: str
    state: State
    counts: np.ndarray
    status: str
    iterations: int
    seconds: float  # wall
    cpu_seconds: float
    rounds: int
    repairs: int

    @property
    def lap(self) -> float:
        return float(self.state.T[:-1].sum())


def refined_trajectory(
    plan,
    world: World,
    v_max: float = V_MAX,
    a_max: float = A_MAX,
    *,
    options: RacingOptions = RacingOptions(),  # noqa: B008 (frozen value)
    spline: Trajectory,
    point_mass: bool = True,
) -> tuple[Trajectory, RacingInfo]:
    """The verified racing line along `plan`'s homotopy, and its info record.

    `spline` is the plan's spline trajectory under the same limits (`planners.motion.trajectory.
    build_trajectory`, which calls this for method "time-optimal"): the initial guess. With
    `point_mass`, the point-mass bound is solved too (from the line).
    """
    wall0, cpu0 = time.perf_counter(), time.process_time()
    _check_request(plan, world, v_max, a_max, options)
    base = _problem(plan, world, "jerk", v_max, a_max, options, spline)
    pm_prob = _problem(plan, world, "point-mass", v_max, a_max, options, spline)
    start = "spline"
    try:
        line = optimise(base, _guess_from(spline, base.counts, "jerk"), world, plan.track, options)
    except PlanningError as first:
        # the spline's acceleration jumps at its joins can leave IPOPT stuck at high limits:
        # start again from the point-mass line (same nodes), whose shape is already the racer's
        try:
            pm = optimise(
                pm_prob,
                _guess_from(spline, pm_prob.counts, "point-mass"),
                world,
                plan.track,
                options,
            )
            line = optimise(base, _jerk_guess(pm), world, plan.track, options)
        except PlanningError:
            raise first from None
        start = "point-mass line (the spline start failed)"
    traj = line_trajectory(line, world, plan.track, v_max, a_max, options, spline.gain)
    bound, bound_status = None, "not asked"
    if point_mass:  # from the line: the same homotopy, and a feasible start
        try:
            bound = optimise(
                pm_prob, as_model(line.state, line.counts, "point-mass"), world, plan.track, options
            )
            bound_status = bound.status
        except PlanningError as e:
            bound_status = " ".join(e.lines)
    info = RacingInfo(
        method=METHOD,
        status=line.status,
        iterations=line.iterations,
        solve_time_s=line.seconds,
        solve_cpu_s=line.cpu_seconds,
        rounds=line.rounds,
        repairs=line.repairs,
        nodes=int(line.counts.sum()) + 1,
        lap_s=traj.lap_duration,
        point_mass_lap_s=bound.lap if bound else None,
        point_mass_status=bound_status,
        point_mass_solve_cpu_s=bound.cpu_seconds if bound else None,
        ratio=traj.lap_duration / bound.lap if bound else None,
        jerk_max=options.jerk_limit(a_max),
        initial_guess=start,
        total_time_s=time.perf_counter() - wall0,
        total_cpu_s=time.process_time() - cpu0,
    )
    return replace(traj, info=info.to_dict()), info


def _check_request(plan, world: World, v_max: float, a_max: float, o: RacingOptions) -> None:
    if not getattr(plan, "solved", True):
        raise PlanningError("racing line: the plan is not solved; nothing to fly")
    for name, value in (
        ("v_max", v_max),
        ("a_max", a_max),
        ("node_spacing", o.node_spacing),
        ("jerk limit", o.jerk_limit(a_max)),
    ):
        if not value > 0:
            raise PlanningError(f"racing line: {name} must be positive, got {value}")
    if o.min_gate_speed >= v_max:
        raise PlanningError(
            f"racing line: min_gate_speed {o.min_gate_speed:g} m/s is not below v_max {v_max:g} m/s"
        )
    if o.thrust_accel_max is not None and o.thrust_accel_max <= GRAVITY:
        raise PlanningError(
            f"racing line: thrust_accel_max {o.thrust_accel_max:g} m/s^2 cannot "
            f"hold the drone up against gravity ({GRAVITY} m/s^2)"
        )
    track = plan.track
    for gid in track.order:
        gate = track.gate(gid)
        half = free_opening(gate, track.margins) / 2 - o.margin
        if half <= 0:
            raise PlanningError(
                f"racing line: gate {gid}'s opening {gate.kind.opening:g} m shrunk by the "
                f"inflation {gate_inflation(track.margins):g} m on each side (and margin "
                f"{o.margin:g} m) leaves nothing to fly through"
            )


def _problem(
    plan, world: World, model: str, v_max: float, a_max: float, o: RacingOptions, spline: Trajectory
) -> Problem:
    track = plan.track
    gates = []
    wp = np.asarray(plan.waypoints, dtype=float)
    for gid, (i, j) in zip(track.order, plan.gate_segments, strict=True):
        gate = track.gate(gid)
        direction = 1.0 if float((wp[j] - wp[i]) @ gate.normal) > 0 else -1.0
        half = free_opening(gate, track.margins) / 2 - o.margin
        gates.append(
            GateConstraint(np.asarray(gate.center, dtype=float), gate.frame, half, direction)
        )
    bounds = [0.0, *spline.gate_times, spline.duration]
    # steps per segment from the spline's arc length over it
    counts = []
    for t0, t1 in zip(bounds[:-1], bounds[1:], strict=True):
        pts = spline.states(np.linspace(t0, t1, 200))[0]
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        counts.append(max(6, int(math.ceil(length / o.node_spacing))))
    jerk = model == "jerk"
    return Problem(
        model=model,
        counts=np.asarray(counts, dtype=int),
        start=np.asarray(spline.start, dtype=float),
        end=np.asarray(track.goal, dtype=float) if track.goal is not None else None,
        gates=tuple(gates),
        arena_low=world.arena_low + o.margin,
        arena_high=world.arena_high - o.margin,
        v_max=v_max,
        a_max=a_max,
        jerk_max=o.jerk_limit(a_max),
        thrust_accel_max=o.thrust_accel_max if jerk else None,
        max_tilt=o.max_tilt if jerk else None,
        min_gate_speed=o.min_gate_speed,
        tail_weight=o.tail_weight,
        smoothing=o.smoothing,
        trust=o.trust,
        max_iter=o.max_iter,
        tol=o.tol,
        acceptable_tol=o.acceptable_tol,
    )


def _guess_from(spline: Trajectory, counts: np.ndarray, model: str) -> State:
    """Nodes on the spline at equal steps within each gate-to-gate segment."""
    bounds = np.array([0.0, *spline.gate_times, spline.duration])
    T = np.diff(bounds)
    times = np.concatenate(
        [bounds[i] + T[i] * np.arange(n) / n for i, n in enumerate(counts)] + [[bounds[-1]]]
    )
    p, v, a = spline.states(times)
    return as_model(
        State(p.T.copy(), v.T.copy(), a.T.copy(), np.zeros((3, len(times) - 1)), T), counts, model
    )


def as_model(state: State, counts: np.ndarray, model: str) -> State:
    """The input of `model` that best matches the node states: jerk from the change of
    acceleration, the point mass's acceleration from the change of velocity."""
    h = np.maximum(state.steps(counts), 1e-9)[None, :]
    if model == "jerk":
        u = np.diff(state.a, axis=1) / h
    else:
        u = np.diff(state.v, axis=1) / h
    return State(state.p, state.v, state.a, u, state.T)


def _jerk_guess(pm: Line) -> State:
    """A jerk-model start from a point-mass line: node accelerations from its inputs."""
    u = pm.state.u
    a = np.zeros_like(pm.state.p)
    a[:, 1:-1] = 0.5 * (u[:, :-1] + u[:, 1:])
    return as_model(State(pm.state.p, pm.state.v, a, u, pm.state.T), pm.counts, "jerk")


def optimise(prob: Problem, guess: State, world: World, track, o: RacingOptions) -> Line:
    """Rounds until the lap stops improving, the dense check, and repair where it cuts a part."""
    margin = np.full(guess.p.shape[1], o.margin)
    state = guess
    totals = [0, 0.0, 0, 0.0]  # iterations, wall seconds, rounds, cpu seconds
    repairs = 0
    while True:
        best = _rounds(prob, state, world, margin, o, totals)
        line = Line(
            prob.model,
            best.state,
            prob.counts,
            best.status,
            totals[0],
            totals[1],
            totals[3],
            totals[2],
            repairs,
        )
        cuts = corner_cuts(line, world)
        if not len(cuts):
            missed = _gate_order_problem(line, track)
            if missed:
                raise PlanningError(f"racing line ({prob.model}): {missed}")
            return line
        if repairs >= o.repairs:
            k = int(cuts[0])
            x, y, z = best.state.p[:, k]
            raise PlanningError(
                f"racing line ({prob.model}): the line still cuts a part between nodes {k} and "
                f"{k + 1} near ({x:.3f}, {y:.3f}, {z:.3f}) after {repairs} repairs"
            )
        for k in cuts:
            margin[max(0, k - 1) : k + 3] += o.repair_step
        repairs += 1
        state = best.state


def _rounds(
    prob: Problem, state: State, world: World, margin: np.ndarray, o: RacingOptions, totals: list
) -> Outcome:
    """Re-linearise the halfspaces at each solution until the lap gains less than
    `o.improvement`; the last round that solved (a failing later round keeps it)."""
    best: Outcome | None = None
    for _ in range(o.rounds):
        planes = halfspaces(state.p.T, world.parts, o.reach, margin)
        out = solve_round(prob, state, planes, warm=totals[2] > 0)
        totals[0] += out.iterations
        totals[1] += out.seconds
        totals[2] += 1
        totals[3] += out.cpu_seconds
        if not out.ok:
            if best is None:
                why = (
                    "the limits and constraints cannot all be met"
                    if "Infeasible" in out.status
                    else "no line found"
                )
                raise PlanningError(
                    f"racing line ({prob.model}): IPOPT failed: {out.status} after "
                    f"{out.iterations} iterations ({why})"
                )
            break
        gain = best.objective - out.objective if best is not None else math.inf
        best, state = out, out.state
        if gain < o.improvement * out.objective:
            break
    return best


def line_poly(line: Line) -> PPoly:
    """Position as a piecewise polynomial in time (cubic for the jerk model, quadratic else)."""
    s = line.state
    x = s.times(line.counts)
    c = np.zeros((4, len(x) - 1, 3))
    if line.model == "jerk":
        c[0] = s.u.T / 6
        c[1] = s.a[:, :-1].T / 2
    else:
        c[1] = s.u.T / 2
    c[2] = s.v[:, :-1].T
    c[3] = s.p[:, :-1].T
    return PPoly(c, x)


def dense_times(line: Line) -> np.ndarray:
    """Times covering every interval with samples <= CHECK_SPACING apart at top speed."""
    x = line.state.times(line.counts)
    vmax = max(float(np.linalg.norm(line.state.v, axis=0).max()), 1e-3)
    per = np.maximum(1, np.ceil(np.diff(x) * vmax / CHECK_SPACING).astype(int))
    parts = [x[i] + (x[i + 1] - x[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.concatenate(parts + [x[-1:]])


def corner_cuts(line: Line, world: World) -> np.ndarray:
    """Intervals (node index) where the dense line meets a part or leaves the arena."""
    poly = line_poly(line)
    t = dense_times(line)
    pts = poly(t)
    bad = np.nonzero(world.segments_collide(pts[:-1], pts[1:]))[0]
    x = line.state.times(line.counts)
    k = np.clip(np.searchsorted(x, t[bad], side="right") - 1, 0, len(x) - 2)
    return np.unique(k)


def _gate_order_problem(line: Line, track) -> str:
    pts = line_poly(line)(dense_times(line))
    passed = gates_passed(pts, track)
    if passed != list(track.order):
        return f"the dense line passes gates {passed}, not the order {list(track.order)}"
    return ""


def line_trajectory(
    line: Line, world: World, track, v_max: float, a_max: float, o: RacingOptions, gain: float
) -> Trajectory:
    """The line as the flight's `Trajectory`: its curve's parameter is time (u(t) = t)."""
    poly = line_poly(line)
    x = line.state.times(line.counts)
    duration = float(x[-1])
    ends = np.concatenate([[0], np.cumsum(line.counts)])
    labels = [f"gate {g}" for g in track.order] + ["end"]
    pieces, spans = [], []
    for i, label in enumerate(labels):
        a, b = int(ends[i]), int(ends[i + 1])
        pieces.append(Piece("leg", line.state.p[:, a : b + 1].T.copy(), f"to {label}"))
        spans.append((float(x[a]), float(x[b])))
    curve = PathCurve(poly, tuple(pieces), tuple(spans), x, line.state.p.T.copy(), np.zeros(0))
    pts = poly(dense_times(line))
    gate_times = tuple(float(x[k]) for k in gate_nodes(line.counts))
    limits = (v_max, a_max, gain)
    return as_trajectory(
        curve, duration, pts, world, track, limits, o.node_spacing, line.repairs, gate_times
    )


def lap_bound(
    plan, world: World, v_max: float, a_max: float, *, spline: Trajectory, node_spacing=0.12
) -> Line:
    """The lower bound of the lap (`racing_nlp` model "bound"): the exact limits, the full
    free opening of every gate (no margin), no minimum crossing speed, parts as halfspaces at
    the samples; halfspace rounds only (a relaxation may cut corners between samples)."""
    o = RacingOptions(margin=0.0, min_gate_speed=0.0, node_spacing=node_spacing, tail_weight=1e-3)
    prob = _problem(plan, world, "bound", v_max, a_max, o, spline)
    prob = replace(prob, arena_low=world.arena_low, arena_high=world.arena_high, smoothing=0.0)
    guess = _guess_from(spline, prob.counts, "point-mass")
    guess = replace(guess, u=np.zeros_like(guess.u))
    margin = np.zeros(guess.p.shape[1])
    totals = [0, 0.0, 0, 0.0]
    best = _rounds(prob, guess, world, margin, o, totals)
    return Line("bound", best.state, prob.counts, best.status, totals[0], totals[1], totals[3],
                totals[2], 0)  # fmt: skip
