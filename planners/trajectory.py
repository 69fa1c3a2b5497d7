"""From a race path to a verified, time-parameterised trajectory (the full-state setpoints).

Pipeline: cut the path at its gate segments and fit each leg (`planners.spline`), time-scale
the curve (`planners.timescale`: time-optimal under v_max and a_max, or the seed's fixed gain),
then verify the *curve*, not only the waypoints: it is sampled every `VERIFY_STEP` of path and
consecutive samples are checked as segments with the analytic checker. Where a stretch collides,
the spacing of the waypoints of that leg around it is halved and the leg refitted (a denser
spline follows the collision-free polyline more closely). If that cannot free it (the planner's
path grazes a part closer than the spline can follow), the leg is flown along its own polyline,
stopping at each corner: slow, but exactly the planner's verified path. If even that collides,
or a straight gate segment does, the plan itself is not free and `TrajectoryError` says where
and against what.

Positions are p(u(t)) with u(t) monotone, so sampling u covers every position the trajectory
takes; samples are at most 1 cm apart and the tangent turns less than `timescale.MAX_TURN` between
them, so a chord strays from the curve by at most 1 cm * MAX_TURN / 8 (25 micrometres).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.interpolate import PPoly

from collision.world import World
from planners.clearance import min_clearance
from planners.errors import FlightError
from planners.settings import TrajectorySettings, validate
from planners.spline import PathCurve, Piece, fit_curve, split_pieces
from planners.timescale import (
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


@dataclass(frozen=True)
class Setpoint:
    """The content of a full-state setpoint at one instant."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray
    yaw: float


@dataclass(frozen=True)
class Trajectory:
    """A plain value: evaluate at any t in [0, duration] (clamped outside)."""

    curve: PathCurve
    time_map: PPoly  # u(t)
    duration: float
    length: float
    yaw: float
    scaling: str
    v_max: float
    a_max: float
    gain: float
    max_spacing: float
    min_clearance_m: float
    nearest_part: str
    refinements: int
    polyline_legs: tuple[str, ...]  # legs flown along their polyline (stop at every corner)
    gate_ids: tuple[int, ...]
    gate_times: tuple[float, ...]  # when the trajectory crosses each gate centre, in race order
    _d1: PPoly = field(repr=False, compare=False, default=None)
    _d2: PPoly = field(repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_d1", self.time_map.derivative(1))
        object.__setattr__(self, "_d2", self.time_map.derivative(2))

    def states(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised (pos, vel, acc), each (N, 3), at times `t`."""
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        u = np.clip(self.time_map(t), 0.0, self.curve.length_u)
        ud, udd = self._d1(t), self._d2(t)
        d1, d2 = self.curve(u, 1), self.curve(u, 2)
        pos = self.curve(u)
        vel = d1 * ud[:, None]
        acc = d2 * (ud**2)[:, None] + d1 * udd[:, None]
        return pos, vel, acc

    def evaluate(self, t: float) -> Setpoint:
        pos, vel, acc = self.states(t)
        return Setpoint(pos[0], vel[0], acc[0], self.yaw)

    @property
    def start(self) -> np.ndarray:
        return self.curve(0.0)

    @property
    def end(self) -> np.ndarray:
        return self.curve(self.curve.length_u)

    @property
    def lap_duration(self) -> float:
        """Planned time from the start to crossing the last gate."""
        return self.gate_times[-1] if self.gate_times else self.duration

    def to_dict(self) -> dict:
        """The trajectory's figures (not the curve itself)."""
        return {
            "scaling": self.scaling, "v_max": self.v_max, "a_max": self.a_max,
            "gain": self.gain, "max_spacing": self.max_spacing, "duration_s": self.duration,
            "lap_duration_s": self.lap_duration, "length_m": self.length,
            "min_clearance_m": self.min_clearance_m, "nearest_part": self.nearest_part,
            "refinements": self.refinements, "polyline_legs": list(self.polyline_legs),
            "gate_ids": list(self.gate_ids), "gate_times_s": list(self.gate_times),
        }


def build_trajectory(
    plan,
    world: World,
    *,
    v_max: float = _DEFAULT.v_max,
    a_max: float = _DEFAULT.a_max,
    max_spacing: float = _DEFAULT.max_spacing,
    scaling: str = _DEFAULT.scaling,
    gain: float = _DEFAULT.gain,
    method: str = _DEFAULT.method,
    repair: bool = True,
) -> Trajectory:
    """The verified trajectory along a `RacePlan`'s path (its waypoints and gate segments).

    The limits are checked by `TrajectorySettings` (a wrong one is a `ConfigError`); `method`
    names how the path becomes a trajectory (today only "spline").
    """
    if not getattr(plan, "solved", True):
        raise TrajectoryError("trajectory: the plan is not solved; nothing to fly")
    s = validate(TrajectorySettings, {"v_max": v_max, "a_max": a_max, "max_spacing": max_spacing,
                                      "scaling": scaling, "gain": gain, "method": method},
                 "build_trajectory")
    return fit_trajectory(
        plan.waypoints,
        plan.gate_segments,
        world,
        gate_ids=tuple(plan.track.order),
        yaw=float(plan.track.start_yaw),
        v_max=s.v_max,
        a_max=s.a_max,
        max_spacing=s.max_spacing,
        scaling=s.scaling,
        gain=s.gain,
        repair=repair,
    )


def fit_trajectory(
    waypoints: np.ndarray,
    gate_segments: Sequence[tuple[int, int]],
    world: World,
    *,
    gate_ids: Sequence[int] = (),
    yaw: float = 0.0,
    v_max: float = _DEFAULT.v_max,
    a_max: float = _DEFAULT.a_max,
    max_spacing: float = _DEFAULT.max_spacing,
    scaling: str = _DEFAULT.scaling,
    gain: float = _DEFAULT.gain,
    repair: bool = True,
    v_start: float = 0.0,
) -> Trajectory:
    """The same from plain arrays: race-path rows and the (i, i+1) rows of each gate segment.
    `v_start`: the speed at the first row (a replan taking over in flight; optimal scaling)."""
    validate(TrajectorySettings, {"v_max": v_max, "a_max": a_max, "max_spacing": max_spacing,
                                  "scaling": scaling, "gain": gain}, "trajectory")
    pieces = split_pieces(waypoints, gate_segments, gate_ids)
    if not pieces:
        raise TrajectoryError("trajectory: the race path has fewer than two distinct points")
    curve, samples, refinements = _free_curve(pieces, world, max_spacing, repair)
    polyline_legs = tuple(p.label for p in curve.pieces if p.mode == "polyline")
    pts = curve(samples.u)
    clearance, part, _ = min_clearance(pts, world.parts)
    if scaling == "optimal":
        time_map = optimal_time_map(curve, samples, v_max, a_max, v_start)
    else:
        time_map = gain_time_map(curve, samples, gain)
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
        v_max=v_max,
        a_max=a_max,
        gain=gain,
        max_spacing=max_spacing,
        min_clearance_m=clearance,
        nearest_part=part,
        refinements=refinements,
        polyline_legs=polyline_legs,
        gate_ids=tuple(gate_ids),
        gate_times=gate_times,
    )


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
