"""From a race path to a verified, time-parameterised trajectory (the full-state setpoints).

Pipeline: cut the path at its gate segments and fit each leg (`planners.motion.spline`), time-scale
the curve (`planners.motion.timescale`: time-optimal under v_max and a_max, or the seed's fixed
gain), then verify the *curve*, not only the waypoints: it is sampled every `VERIFY_STEP` of path
and consecutive samples are checked as segments with the analytic checker. Where a stretch collides,
the spacing of the waypoints of that leg around it is halved and the leg refitted (a denser spline
follows the collision-free polyline more closely). If that cannot free it (the planner's path grazes
a part closer than the spline can follow), the leg is flown along its own polyline, stopping at each
corner: slow, but exactly the planner's verified path. If even that collides, or a straight gate
segment does, the plan itself is not free and `TrajectoryError` says where and against what.

`build_trajectory` with `method = "time-optimal"` settings goes on from this spline to the
racing line (`planners.motion.racing_line`, compiled; `refine` adds the CasADi solve): the same
`Trajectory` type, its curve parameterised by time, with the optimiser's record in `info`; if
the line fails, the spline is returned and `info` says so.

Positions are p(u(t)) with u(t) monotone, so sampling u covers every position the trajectory
takes; samples are at most 1 cm apart and the tangent turns less than `timescale.MAX_TURN` between
them, so a chord strays from the curve by at most 1 cm * MAX_TURN / 8 (25 micrometres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from collision.world import World
from planners.errors import FlightError
from planners.motion.clearance import nearest_approach
from planners.motion.curve import Trajectory
from planners.motion.racing_types import RacingOptions
from planners.motion.settings import TrajectorySettings
from planners.motion.spline import PathCurve, Piece, fit_curve, split_pieces
from planners.motion.timescale import (
    CurveSamples,
    gain_time_map,
    optimal_time_map,
    sample_curve,
)

VERIFY_STEP = 0.01  # metres of path between verification samples
MIN_SPACING = 0.01  # refinement stops here: below it the leg's own polyline is at fault
REFINE_REACH = 0.4  # metres of leg either side of a collision whose spacing is halved
_DEFAULT = TrajectorySettings()  # the one place the limits' defaults live is that model
DEFAULT_GAIN = _DEFAULT.gain  # m/s: the seed-style fixed scaling's path speed


class TrajectoryError(FlightError):
    """The trajectory cannot be made collision-free: nothing can be flown."""


def build_trajectory(
    plan,
    world: World,
    settings: TrajectorySettings = _DEFAULT,
    *,
    repair: bool = True,
    racing: RacingOptions | None = None,
    fallback: bool = True,
) -> Trajectory:
    """The verified trajectory along a `RacePlan`'s path (its waypoints and gate segments).

    `settings` (validated: a `TrajectorySettings`, or a model built on it such as the flight
    settings) are the limits and the method: "spline" fits the plan's path and time-scales
    it; "time-optimal" makes the compiled racing line (`planners.motion.racing_line`, tuned by
    `racing`) in the spline's homotopy, and with `refine` goes on with the CasADi / IPOPT solve
    from it. When the line fails the spline is returned with `info["fallback"]` (and
    `info["fallback_reason"]`) saying why (or, with `fallback=False`, the `PlanningError` is
    raised); a gate no line can cross within the limits is `racing_line.UnflyableGate` (a
    flight error, never a fallback).
    """
    if not getattr(plan, "solved", True):
        raise TrajectoryError("trajectory: the plan is not solved; nothing to fly")
    s = _checked(settings)
    spline = fit_trajectory(
        plan.waypoints,
        plan.gate_segments,
        world,
        s,
        gate_ids=tuple(plan.track.order),
        yaw=float(plan.track.start_yaw),
        repair=repair,
    )
    if s.method == "spline":
        return spline
    from planners.errors import PlanningError
    from planners.motion.racing_line import racing_trajectory

    try:
        return racing_trajectory(
            plan,
            world,
            s.v_max,
            s.a_max,
            spline=spline,
            options=line_options(s, racing),
            refine=s.refine,
        )[0]
    except PlanningError as e:
        if not fallback:
            raise
        return spline_instead(spline, " ".join(e.lines))


def spline_instead(spline: Trajectory, reason: str) -> Trajectory:
    """The spline flown where the racing line was asked for, its record saying why."""
    return replace(
        spline,
        info={
            "method": "spline",
            "requested": "time-optimal",
            "status": "fallback",
            "fallback": reason,
            "fallback_reason": reason,
            "bound": None,
            "ratio": None,
        },
    )


def line_options(settings: TrajectorySettings, racing: RacingOptions | None) -> RacingOptions:
    """The racing line's options under `settings`' own line limits (`jerk_max`): `racing` (the
    vehicle's thrust and lean, the tuning) with the settings' values put over it."""
    options = racing or RacingOptions()
    if settings.jerk_max is not None:
        options = replace(options, jerk_max=settings.jerk_max)
    return options


def fit_trajectory(
    waypoints: np.ndarray,
    gate_segments: Sequence[tuple[int, int]],
    world: World,
    settings: TrajectorySettings = _DEFAULT,
    *,
    gate_ids: Sequence[int] = (),
    yaw: float = 0.0,
    repair: bool = True,
    v_start: float = 0.0,
) -> Trajectory:
    """The spline from plain arrays: race-path rows and the (i, i+1) rows of each gate segment,
    under `settings`' limits and scaling (`method` is `build_trajectory`'s).
    `v_start`: the speed at the first row (a replan taking over in flight; optimal scaling)."""
    s = _checked(settings)
    max_spacing, scaling = s.max_spacing, s.scaling
    pieces = split_pieces(waypoints, gate_segments, gate_ids)
    if not pieces:
        raise TrajectoryError("trajectory: the race path has fewer than two distinct points")
    curve, samples, refinements = _free_curve(pieces, world, max_spacing, repair)
    polyline_legs = tuple(p.label for p in curve.pieces if p.mode == "polyline")
    pts = curve(samples.u)
    clearance, part, _ = nearest_approach(pts, world.parts)  # compiled: a replan's 4 ms
    if scaling == "optimal":
        time_map = optimal_time_map(curve, samples, s.v_max, s.a_max, v_start)
    else:
        time_map = gain_time_map(curve, samples, s.gain)
    duration = float(time_map.x[-1])
    # gate centres are the midpoints of the straight gate spans
    u_dense = time_map(np.linspace(0.0, duration, 20001))
    t_dense = np.linspace(0.0, duration, 20001)
    gate_times = tuple(
        float(np.interp(0.5 * (a + b), np.maximum.accumulate(u_dense), t_dense))
        for (a, b), p in zip(curve.spans, curve.pieces, strict=True)
        if p.kind == "gate"
    )
    return Trajectory(
        curve=curve,
        time_map=time_map,
        duration=duration,
        length=float(samples.s[-1]),
        yaw=yaw,
        scaling=scaling,
        v_max=s.v_max,
        a_max=s.a_max,
        gain=s.gain,
        max_spacing=max_spacing,
        min_clearance_m=clearance,
        nearest_part=part,
        refinements=refinements,
        polyline_legs=polyline_legs,
        gate_ids=tuple(gate_ids),
        gate_times=gate_times,
    )


def _checked(settings: TrajectorySettings) -> TrajectorySettings:
    """Settings arrive validated (pydantic checked them when they were made); anything else is
    a caller's mistake, said in one line."""
    if not isinstance(settings, TrajectorySettings):
        raise TypeError(
            f"trajectory: settings must be a TrajectorySettings, got {type(settings).__name__}"
        )
    return settings


def _free_curve(
    pieces: list[Piece], world: World, max_spacing: float, repair: bool
) -> tuple[PathCurve, CurveSamples, int]:
    spacing = [np.full(len(p.points) - 1, float(max_spacing)) for p in pieces]
    refinements = 0
    while True:
        curve = fit_curve(pieces, spacing)
        samples = sample_curve(curve, VERIFY_STEP)
        pts = curve(samples.u)
        bad = np.nonzero(world.segments_collide(pts[:-1], pts[1:]))[0]
        if len(bad) == 0:
            return curve, samples, refinements
        stuck = []
        refined = set()
        for i in bad:
            u_mid = 0.5 * (samples.u[i] + samples.u[i + 1])
            k = curve.piece_at(u_mid)
            if k in refined:
                continue
            piece = pieces[k]
            if piece.kind == "gate" or piece.mode == "polyline" or not repair:
                stuck.append((i, piece))
                continue
            chord = np.concatenate(
                [[0.0], np.cumsum(np.linalg.norm(np.diff(piece.points, axis=0), axis=1))]
            )
            local = u_mid - curve.spans[k][0]
            near = (chord[1:] >= local - REFINE_REACH) & (chord[:-1] <= local + REFINE_REACH)
            if spacing[k][near].max() / 2 < MIN_SPACING:
                pieces[k] = replace(piece, mode="polyline")  # fly the planner's own path
                refined.add(k)
                continue
            spacing[k][near] = np.maximum(spacing[k][near] / 2, MIN_SPACING / 2)
            refined.add(k)
        if stuck:
            raise TrajectoryError(_collision_lines(world, pts, stuck, repair))
        refinements += 1


def _collision_lines(world: World, pts: np.ndarray, stuck: list, repair: bool) -> list[str]:
    lines, seen = [], set()
    for i, piece in stuck:
        hits = world.segments_hit_parts(pts[i : i + 1], pts[i + 1 : i + 2])[0]
        names = [n for n, h in zip(world.part_names, hits, strict=True) if h] or ["the arena"]
        key = (piece.label, tuple(names))
        if key in seen:
            continue
        seen.add(key)
        x, y, z = pts[i]
        why = (
            "a straight gate segment collides: the plan itself is not free"
            if piece.kind == "gate"
            else "verification only (repair off)"
            if not repair
            else "even the leg's own polyline collides: the plan is not free"
        )
        lines.append(
            f"trajectory: {piece.label} hits {', '.join(names)} near "
            f"({x:.3f}, {y:.3f}, {z:.3f}); {why}"
        )
    return lines
