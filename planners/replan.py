"""Replanning in flight: the remaining legs planned again from a point on the current
trajectory, and the new trajectory joined to the old one.

The new trajectory starts where the old reference was when the replan was asked for (its
position, and its speed through the time scaling's `v_start`), but takes over only later: when
the replan is ready (`t_switch`). From there it is blended in over `BLEND_S` with a quintic
weight whose first and second derivatives vanish at both ends, so the joined reference keeps
position, velocity and acceleration continuous (both trajectories are C2 where they meet).
With `limits.method` "time-optimal" the replanned spline is the guide of the compiled racing
line from the current state (`planners.motion.racing_line.racing_rest`); if that line cannot be
made, the spline is kept and the replan says so in `ReplanResult.line_fallback`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from collision.track import Track
from collision.world import World
from planners.legs import race_legs
from planners.motion.curve import Setpoint, Trajectory
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import fit_trajectory, line_options
from planners.problem import Budget
from planners.race import join_legs, leg_problem
from planners.registry import get_planner, resolve_params
from planners.settings import PlanSettings

BLEND_S = 0.3  # seconds over which a replanned trajectory is blended in
LINE_WAIT_S = 0.05  # s a replan in flight waits for the racing line before taking the spline


def smoothstep(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintic smoothstep b(x) on [0, 1] and its first two derivatives in x."""
    x = np.clip(x, 0.0, 1.0)
    b = x**3 * (10 - 15 * x + 6 * x**2)
    db = 30 * x**2 * (1 - x) ** 2
    ddb = 60 * x * (1 - x) * (1 - 2 * x)
    return b, db, ddb


@dataclass(frozen=True)
class JoinedTrajectory:
    """`old` until `t_switch`, then `new` (started at `t_plan` on old's clock) blended in.

    Looks like a `Trajectory` to the flight (states, evaluate, duration, start, end, yaw,
    gate_times); other figures (limits, clearance) are the first trajectory's.
    """

    old: Trajectory | JoinedTrajectory
    new: Trajectory
    t_plan: float
    t_switch: float
    first_gate: int  # index in the race order of new's first gate
    blend: float = BLEND_S
    gate_times: tuple[float, ...] = field(init=False)
    gate_ids: tuple[int, ...] = field(init=False)

    def __post_init__(self) -> None:
        times = tuple(self.old.gate_times[: self.first_gate]) + tuple(
            self.t_plan + t for t in self.new.gate_times
        )
        ids = tuple(self.old.gate_ids[: self.first_gate]) + tuple(self.new.gate_ids)
        object.__setattr__(self, "gate_times", times)
        object.__setattr__(self, "gate_ids", ids)

    @property
    def duration(self) -> float:
        return self.t_plan + self.new.duration

    @property
    def yaw(self) -> float:
        return self.old.yaw

    @property
    def start(self) -> np.ndarray:
        return self.old.start

    @property
    def end(self) -> np.ndarray:
        return self.new.end

    @property
    def lap_duration(self) -> float:
        return self.gate_times[-1] if self.gate_times else self.duration

    @property
    def first(self) -> Trajectory:
        return self.old.first if isinstance(self.old, JoinedTrajectory) else self.old

    def __getattr__(self, name: str):  # limits, clearance, ... : the first trajectory's
        if name.startswith("_") or name in ("old", "new"):
            raise AttributeError(name)
        return getattr(self.first, name)

    def states(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, self.duration)
        pos, vel, acc = (np.zeros((len(t), 3)) for _ in range(3))
        # past the blend the reference is new's alone (b = 1): old, a chain of joins after a few
        # replans, is evaluated only where it still counts
        mixed = t < self.t_switch + self.blend
        if mixed.any():
            pos[mixed], vel[mixed], acc[mixed] = self.old.states(t[mixed])
        late = t >= self.t_switch
        if late.any():
            tl = t[late]
            pn, vn, an = self.new.states(tl - self.t_plan)
            po, vo, ao = pos[late], vel[late], acc[late]
            b, db, ddb = smoothstep((tl - self.t_switch) / self.blend)
            b, db, ddb = b[:, None], db[:, None] / self.blend, ddb[:, None] / self.blend**2
            pos[late] = (1 - b) * po + b * pn
            vel[late] = (1 - b) * vo + b * vn + db * (pn - po)
            acc[late] = (1 - b) * ao + b * an + 2 * db * (vn - vo) + ddb * (pn - po)
        return pos, vel, acc

    def evaluate(self, t: float) -> Setpoint:
        pos, vel, acc = self.states(t)
        return Setpoint(pos[0], vel[0], acc[0], self.yaw)

    def to_dict(self) -> dict:
        return {
            **self.first.to_dict(),
            "duration_s": self.duration,
            "lap_duration_s": self.lap_duration,
            "gate_times_s": list(self.gate_times),
        }


@dataclass(frozen=True)
class ReplanResult:
    """A new trajectory for the rest of the race, or why there is none."""

    trajectory: Trajectory | None
    legs: int  # legs planned again
    failure: str = ""
    line_fallback: str = ""  # time-optimal asked, the spline kept: why
    line_cpu_s: float | None = None  # CPU time of the line's re-solve (None: not tried)
    unwaited_s: float = 0.0  # wall time the line took beyond `line_wait_s`: not waited for
    leg_paths: tuple = ()  # the legs' paths (K, 3) flown now: the next replan may reuse them
    # a racing line done after `line_wait_s` (late for it, or the polish the deadline left out,
    # run after the line was delivered: `unwaited_s` has its time), from the same start, and the
    # `time.perf_counter()` it was done at: it may take over then (`experiments.flight.sensing`)
    later: Trajectory | None = None
    later_at: float | None = None


@dataclass(frozen=True)
class InFlight:
    """What a replan in flight carries from the race. `run_out`: the path goes on past the
    last gate before it stops (`planners.motion.racing_ground.run_out`, lsy's clock). `reuse`:
    leg paths flown (the race plan's, the last replan's); a leg with the same ends whose path
    is still free keeps it instead of being planned again (the planner's corners, and with
    them the line's route, stay as they were). `seed`: the racing line's re-solve searches
    only what changed since the line flown (`planners.motion.racing_warm`)."""

    run_out: bool = False
    reuse: tuple = ()
    seed: bool = False


APPROACH_STEP = 0.05  # m between the approach points tried along a gate's normal
APPROACH_STEPS = 8  # further out along the normal: up to 0.4 m beyond the nominal point
AROUND_RADII = (0.05, 0.1, 0.15, 0.2, 0.25, 0.3)  # m: rings of points tried around it
AROUND_DIRECTIONS = 24


def _sphere(n: int) -> np.ndarray:
    """`n` unit vectors spread over the sphere (a Fibonacci lattice: fixed, so the search is
    deterministic)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    r = np.sqrt(1 - z * z)
    phi = np.pi * (1 + 5**0.5) * k
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def free_approach(
    gate, point: np.ndarray, other: np.ndarray, world: World, arena_margin: float = 0.0
) -> np.ndarray | None:
    """A free stand-in for `point`, an approach point of `gate` that is blocked in `world`
    (a seen pole beside a gate still at its nominal pose, say): first further out along the
    gate's normal, then the nearest of rings of points around it, each with a free straight
    pass to `other` (the gate's other approach point) through the opening. None when none is.
    """
    from collision.gates import gate_crossings

    c = np.asarray(gate.center, dtype=float)
    out = np.asarray(point, dtype=float) - c
    d = float(np.linalg.norm(out))
    if d == 0:
        return None
    axis = out / d
    candidates = [c + axis * (d + k * APPROACH_STEP) for k in range(1, APPROACH_STEPS + 1)]
    dirs = _sphere(AROUND_DIRECTIONS)
    for r in AROUND_RADII:
        candidates += list(np.asarray(point, dtype=float) + r * dirs)
    other = np.asarray(other, dtype=float)
    for q in candidates:
        if world.point_collides(q) or not bool(np.all(q > world.arena_low)):
            continue
        if not bool(np.all(q < world.arena_high)):
            continue
        if world.segments_collide(q[None, :], other[None, :])[0]:
            continue
        if gate_crossings(np.array([q, other]), gate):
            return q
    return None


def free_approaches(known: Track, legs: list, first: int, world: World) -> list:
    """`legs` with every blocked approach point of the gates from leg `first` on moved to a
    free one (`free_approach`); a point no search frees is left (the replan then fails)."""
    legs = list(legs)
    for i in range(first, len(legs)):
        leg = legs[i]
        if not leg.to_label.startswith("gate ") or i + 1 >= len(legs):
            continue
        gate = known.gate(int(leg.to_label.split()[-1]))
        entry = np.asarray(leg.goal, dtype=float)
        exit_ = np.asarray(legs[i + 1].start, dtype=float)
        if world.point_collides(entry):
            moved = free_approach(gate, entry, exit_, world)
            if moved is not None:
                legs[i] = replace(leg, goal=moved)
                entry = moved
        if world.point_collides(exit_):
            moved = free_approach(gate, exit_, entry, world)
            if moved is not None:
                legs[i + 1] = replace(legs[i + 1], start=moved)
    return legs


def replan_rest(
    known: Track,
    world: World,
    s: PlanSettings,
    limits: TrajectorySettings,
    traj,
    t: float,
    next_gate: int,
    replan_index: int,
    legs: list | None = None,
    racing=None,
    line_wait_s: float | None = None,
    flight: InFlight | None = None,
) -> ReplanResult:
    """Plan the race's rest on `known` (what the drone knows now) from `traj`'s reference at
    `t`: through gate `known.order[next_gate]` onward, with the settings' planner and budget.

    A reference already past the next gate's entry point flies straight on through the gate's
    exit when that line is free (else it is planned back to the entry like any leg start).
    Leg seeds derive from the plan's seed and `replan_index`, so a replan is reproducible for
    the same knowledge. `legs` (the whole race's, default `race_legs(known)`) may carry
    approach points moved off blocked ones (`free_approaches`).

    With `limits.method` "time-optimal" the racing line is re-solved from the reference's
    position and velocity; `line_wait_s` (wall seconds, None: no deadline) is how long the
    replan waits for it: a line not made by then is dropped for the spline, as a flight
    computer running both would take the spline at the deadline (`unwaited_s`: the time the
    line took beyond it, which such a computer never waits). `flight`: what the flight
    carries over (`InFlight`: the run-out past the last gate, the leg paths flown).
    """
    flight = flight or InFlight()
    run_out, reuse = flight.run_out, flight.reuse
    pos, vel, _ = (np.array(a[0], dtype=float) for a in traj.states(t))
    legs = race_legs(known, s.approach) if legs is None else list(legs)
    order = list(known.order)
    if next_gate >= len(order):
        return ReplanResult(None, 0, "")  # past the last gate: nothing to replan
    rest = legs[next_gate:]
    lead = gate_lead(known, legs, next_gate, pos, world, s.approach)  # the run through it
    if lead is not None:
        rest = rest[1:]
    else:
        rest = [replace(rest[0], start=pos)] + rest[1:]
        tip = _lead_in(pos, vel, world)
        if tip is not None:  # the planned leg starts ahead, along the current velocity
            rest[0] = replace(rest[0], start=tip)
    spec = get_planner(s.planner)
    params = resolve_params(spec, s.params, "replan", "params")
    if s.simplify and "simplify" in params:
        params["simplify"] = True
    seed = int(np.random.SeedSequence([s.seed, 1 + replan_index]).generate_state(1)[0])
    budget = Budget(s.iterations, s.time_limit)
    results = [
        _reused(leg, reuse, world)
        or spec.solve(leg_problem(leg, world, budget, seed, s.dims), params)
        for leg in rest
    ]
    if rest:
        waypoints, segments, failure = join_legs(known, rest, results, s.approach)
    else:
        waypoints, segments, failure = np.zeros((0, 3)), (), ""
    if failure:
        return ReplanResult(None, len(rest), f"replan: {failure}")
    leg_paths = tuple(np.asarray(r.waypoints, dtype=float) for r in results)
    if lead is None and len(waypoints) and np.any(waypoints[0] != pos):
        waypoints = np.vstack([pos, waypoints])
        segments = tuple((a + 1, b + 1) for a, b in segments)
    if lead is not None:  # pos -> the gate's exit, where the next leg (if any) starts
        if len(waypoints):
            waypoints = np.vstack([pos, waypoints])
            segments = ((0, 1),) + tuple((a + 1, b + 1) for a, b in segments)
        else:
            waypoints, segments = np.vstack([pos, lead]), ((0, 1),)
    if run_out:  # on past the last gate, as the first trajectory (lsy's clock)
        from planners.motion.racing_ground import run_out as beyond

        waypoints, segments = beyond(waypoints, segments, world)
    from planners.motion.trajectory import TrajectoryError

    try:
        new = fit_trajectory(
            waypoints,
            segments,
            world,
            limits,
            gate_ids=tuple(order[next_gate:]),
            yaw=traj.yaw,
            v_start=float(np.linalg.norm(vel)),
        )
    except TrajectoryError as e:
        return ReplanResult(None, len(rest), f"replan: {e.lines[0] if e.lines else e}")
    fallback, line_cpu, unwaited = "", None, 0.0
    later, later_at = None, None  # a line done after the replan's wait, and when it was done
    stalls = _stalls(new)
    if limits.method == "time-optimal" and lead is None:
        from planners.errors import FlightError, PlanningError
        from planners.motion.racing_line import racing_rest
        from planners.motion.racing_warm import flown_line

        # the openings shrink by the replan world's margins (nominal: the objects seen are
        # known), not by the inflation of the track's uncertainty
        line_track = known.nominal() if known.margins.cover else known
        c0, w0 = time.process_time(), time.perf_counter()
        finish = None
        flown = flown_line(traj, t) if flight.seed else None
        try:
            line, finish = racing_rest(new, waypoints, segments, line_track, order[next_gate:],
                                       world, vel, line_options(limits, racing),
                                       deadline_s=line_wait_s, flown=flown)  # fmt: skip
        except (PlanningError, FlightError) as e:  # incl. a gate the known margins close
            line, fallback = None, " ".join(e.lines)
        line_cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        if line is not None and _lands_on_a_part(line, world):
            line, finish = None, None
            fallback = (
                "racing line (in flight): it stops above a part, and the landing below its end "
                "would hit it"
            )
        if line_wait_s is not None and wall > line_wait_s:  # given up at the deadline
            unwaited = wall - line_wait_s
            fallback = (
                f"racing line (in flight): not made within {1e3 * line_wait_s:.0f} ms "
                f"(it took {1e3 * wall:.0f} ms{': ' + fallback if fallback else ''})"
            )
            later = line  # what the flight computer had when it was done: it takes over then
        elif line is not None:
            new = line
        if line_wait_s is not None and finish is not None:  # polished after the deadline
            w1 = time.perf_counter()
            polished = finish()
            unwaited += time.perf_counter() - w1
            if polished.lap_duration < line.lap_duration and not _lands_on_a_part(polished, world):
                later = polished
        if later is not None:
            later_at = time.perf_counter()
    elif limits.method == "time-optimal":
        fallback = "inside a gate: the spline flies on through it"
    if stalls and new.method != "time-optimal":  # flown, it would hover there for ever
        return ReplanResult(None, len(rest), f"replan: {stalls}")
    return ReplanResult(
        new,
        len(rest) + (lead is not None),
        line_fallback=fallback,
        line_cpu_s=line_cpu,
        unwaited_s=unwaited,
        leg_paths=leg_paths,
        later=later,
        later_at=later_at,
    )


LAND_Z = 0.05  # m: the landing below a trajectory's end is checked down to this height


def _lands_on_a_part(traj: Trajectory, world: World) -> bool:
    """Does the vertical landing from `traj`'s end meet a part (a line braking to rest just
    past a slow last gate stops above the gate's stand: measured on lsy level 2)?"""
    end = np.asarray(traj.end, dtype=float)
    below = np.array([end[0], end[1], min(LAND_Z, end[2])])
    return bool(world.segments_collide(end[None, :], below[None, :])[0])


REUSE_TOL = 1e-6  # m: a path planned before serves a leg whose ends are these close to its own


def _reused(leg, paths, world: World):
    """A solved `LegResult` of a path in `paths` with `leg`'s ends that is free in `world`, or
    None."""
    from planners.problem import LegResult, path_length

    a, b = np.asarray(leg.start, dtype=float), np.asarray(leg.goal, dtype=float)
    for p in paths:
        if len(p) < 2 or np.abs(p[0] - a).max() > REUSE_TOL or np.abs(p[-1] - b).max() > REUSE_TOL:
            continue
        if world.segments_collide(p[:-1], p[1:]).any():
            continue
        return LegResult(p, True, path_length(p), 0.0, 0.0, 0, 0, 0, ())
    return None


STALL_FACTOR = 20.0  # a spline taking this many times its length at v_max (+ 10 s) stalls


def _stalls(traj: Trajectory) -> str:
    """Why the replanned spline cannot be flown ("" if it can): a path with a cusp (rows of
    the planner's path a few mm apart, measured on lsy level 2) is scaled to a standstill
    there, and its duration runs to days."""
    bound = STALL_FACTOR * traj.length / max(traj.v_max, 1e-9) + 10.0
    if traj.duration <= bound:
        return ""
    return (
        f"the replanned spline stalls ({traj.duration:.3g} s for {traj.length:.2f} m: its "
        "speed drops to zero at a cusp of the path)"
    )


LEAD_IN_S = 0.1  # s of the current velocity the replanned path first runs along
LEAD_IN_MAX = 0.3  # m


def _lead_in(pos: np.ndarray, vel: np.ndarray, world: World) -> np.ndarray | None:
    """A point ahead of `pos` along `vel` (so the new curve leaves along the old one's
    tangent and the blend stays gentle), or None when slow or when that line is not free."""
    speed = float(np.linalg.norm(vel))
    if speed < 0.1:
        return None
    tip = pos + vel / speed * min(LEAD_IN_MAX, speed * LEAD_IN_S)
    if world.segments_collide(pos[None, :], tip[None, :])[0]:
        return None
    return tip


def gate_lead(known: Track, legs: list, next_gate: int, pos: np.ndarray, world: World,
              approach: float) -> np.ndarray | None:  # fmt: skip
    """The next gate's exit when `pos` is already past its entry point and the straight run
    from `pos` to the exit is free (the replan flies through the gate it is in); else None."""
    entry = np.asarray(legs[next_gate].goal, dtype=float)
    exit_ = np.asarray(
        legs[next_gate + 1].start
        if next_gate + 1 < len(legs)
        else _last_exit(known, legs[next_gate], approach),
        dtype=float,
    )
    inside = float(np.dot(pos - entry, exit_ - entry)) > 0.0
    if inside and not world.segments_collide(pos[None, :], exit_[None, :])[0]:
        return exit_
    return None


def _last_exit(track: Track, leg, approach: float) -> np.ndarray:
    from planners.legs import gate_passage

    return gate_passage(track.gate(int(leg.to_label.split()[-1])), leg.start, approach)[1]


def wait_steps(latency_s: float, ctrl_freq: int) -> int:
    """Control steps the old trajectory is still flown while a replan takes `latency_s`."""
    return max(1, math.ceil(latency_s * ctrl_freq - 1e-12))
