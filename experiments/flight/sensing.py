"""What the drone knows in flight, and the replans that follow from what it sees.

The simulator holds the true track. The planner's knowledge starts as the nominal track; an
object's true pose joins it when the drone's centre comes closer than the track's
`sensor_range` to the object's true position, measured in x and y (a gate's centre, a pole's
axis), the rule of lsy_drone_racing (its `race_core` compares the horizontal distance).
When a newly seen object is not where it was thought, the remaining legs are replanned
(`planners.replan.replan_rest`) from where the reference will be when the replan is ready,
with the race's planner and budget. The replan's latency is its real wall time (`latency =
"measured"`, the default) or a fixed number of seconds of simulated time (`latency = 0.05`: the
flight no longer depends on the machine's load); the old trajectory is flown on for that time
rounded up to control steps before the new one takes over, blended in over the longest blend
that stays free (`free_join`). Records keep both: the latency flown and the wall time measured.
With `--trajectory time-optimal` a replan re-solves the racing line from the reference's state
and waits for it at most `LINE_WAIT_S` of wall time (measured latency) before flying the
replanned spline; the record says which flew (`method`) and why not the line (`line_fallback`).
A flight computer goes on after that wait, and so does the replan: a line done after it (late
for it, or with the polish the wait left out) takes over when it is done, measured on the wall
clock, where it is faster than what flies (`Later`, the record's `later_s`); while a late line
is being made, the old trajectory flies on instead of the spline where it stays free and short
of the next gate until the line takes over (`holds_until`). On lsy level 2 (100 trials, measured
latency) these took the mean race time from 5.18 s to 4.70-4.75 s (91-95 of 100), and with the
zones braking at half of a_max to 4.78-4.84 s (94-98 of 100).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace

import numpy as np

from collision.track import Track
from collision.world import World
from experiments.flight.shifted import within_vehicle
from experiments.trials import moved
from planners.legs import race_legs
from planners.motion.curve import Trajectory
from planners.motion.settings import TrajectorySettings
from planners.replan import (
    BLEND_S,
    LINE_WAIT_S,
    InFlight,
    JoinedTrajectory,
    ReplanResult,
    free_approaches,
    gate_lead,
    replan_rest,
    wait_steps,
)
from planners.settings import PlanSettings


@dataclass(frozen=True)
class Replan:
    """One replan: when (flight clock, s), what triggered it, how long it took."""

    time_s: float
    trigger: str  # the moved objects seen, e.g. "gate 2, pole 1"
    distance_m: float  # drone to the (first) trigger object when it was seen
    latency_s: float  # the latency flown: wall time of planning + trajectory, or the fixed one
    wait_s: float  # the latency rounded up to control steps: the old trajectory flown meanwhile
    legs: int  # legs planned again
    failure: str = ""
    # the wall time it really took (None: not recorded); a racing line not made within
    # `LINE_WAIT_S` is in it, not in `latency_s`: the flight took the spline at the deadline
    measured_s: float | None = None
    latency: str = "measured"  # "measured", or "fixed" (the settings' seconds were flown)
    # what the new trajectory is: "spline" or "time-optimal"; the line not re-solved, the
    # current trajectory flies on: "shifted" (moved onto the gates seen) or "kept" (as it is)
    method: str = "spline"
    line_fallback: str = ""  # time-optimal asked, the spline flown: why
    # flight time a racing line done after the wait took over (late for it, or polished after
    # it: `planners.replan.ReplanResult.later`); None: none did
    later_s: float | None = None

    def to_dict(self) -> dict:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def cause(trigger: str, distance_m: float | None = None) -> str:
    """What a replan was for, in words: the objects seen (and how far), or the line again."""
    if trigger == LINE_AGAIN:
        return "asking for the racing line again"
    return f"after seeing {trigger}" + ("" if distance_m is None else f" at {distance_m:.2f} m")


class Sensing:
    """The nominal track, with each object's true pose once it has been seen."""

    def __init__(self, nominal: Track, true: Track) -> None:
        if len(nominal.gates) != len(true.gates) or len(nominal.obstacles) != len(true.obstacles):
            raise ValueError("the true track must have the nominal track's objects")
        self.nominal, self.true = nominal, true
        self.range = nominal.uncertainty.sensor_range
        self.gates = list(nominal.gates)
        self.poles = list(nominal.obstacles)
        self.seen: dict[str, float] = {}  # object -> flight time it was seen
        self._points = [
            (f"gate {g.id}", "gate", i, np.asarray(g.center, dtype=float))
            for i, g in enumerate(true.gates)
        ]
        self._points += [
            (f"pole {j + 1}", "pole", j, np.array([*o.pos, o.height]))
            for j, o in enumerate(true.obstacles)
        ]

    def observe(self, pos: np.ndarray, t: float) -> list[tuple[str, float]]:
        """Objects newly within range of `pos` that are not where the nominal track has them:
        (name, distance). Every object in range becomes known, moved or not."""
        out = []
        for name, kind, i, point in self._points:
            if name in self.seen:
                continue
            d = float(np.linalg.norm(np.asarray(pos, dtype=float)[:2] - point[:2]))
            if d >= self.range:
                continue
            self.seen[name] = t
            if kind == "gate":
                self.gates[i] = self.true.gates[i]
                if moved(self.nominal.gates[i], self.true.gates[i]):
                    out.append((name, d))
            else:
                self.poles[i] = self.true.obstacles[i]
                if moved(self.nominal.obstacles[i], self.true.obstacles[i]):
                    out.append((name, d))
        return out

    def unseen_uncertain(self, gate_ids) -> list[int]:
        """Of `gate_ids`, the gates whose pose is uncertain and not yet seen."""
        return unseen_uncertain(self.nominal, gate_ids, self.seen)

    def known(self) -> Track:
        """The track as the planner may know it now."""
        return replace(self.nominal, gates=tuple(self.gates), obstacles=tuple(self.poles))


def unseen_uncertain(track: Track, gate_ids, seen=()) -> list[int]:
    """Of `gate_ids`, the gates of `track` whose pose bounds are not exact and that are not in
    `seen` (names "gate N"): a minimum-time line through them would use an opening that may
    not be where the nominal track has it."""
    index = {g.id: i for i, g in enumerate(track.gates)}
    out = []
    for gid in gate_ids:
        bounds = track.uncertainty.gate(index[gid])
        exact = not (any(bounds.low) or any(bounds.high))
        if not exact and f"gate {gid}" not in seen:
            out.append(gid)
    return out


def zoned_racing(racing, track: Track, gate_ids, latency_s: float, a_max: float):
    """`racing` (the line's options) with a speed zone round each of `gate_ids` (gates of
    `track` not yet seen, at their nominal poses): the line races, but slows where such a
    gate may be seen enough for a re-solve `latency_s` later to reach its true opening
    (`planners.motion.racing_sensing`)."""
    from planners.motion.racing_point_mass import WINDOW_SLACK, shaping_shift
    from planners.motion.racing_sensing import correctable_zones

    shrink = racing.line_margin + shaping_shift(a_max, racing) + WINDOW_SLACK
    zones = correctable_zones(
        track, gate_ids, latency_s, a_max, shrink=shrink, min_speed=racing.min_gate_speed
    )
    return replace(racing, speed_zones=zones)


# s a measured replan takes before its line is begun (free approaches, the legs, the spline:
# 10-18 ms median on lsy level 2, `experiments.perf.replan_line`); its latency is that and the
# line's wait: 63-65 ms median over 100 trials, where the zones allowed the wait alone
REPLAN_BEFORE_LINE_S = 0.015


def zone_latency(latency: str | float) -> float:
    """The latency the zones allow for: the fixed one, or a measured replan's (the most it
    waits for the line, and what comes before the line). Measured on lsy level 2, 100 trials:
    zones for 50 ms gave 91 and 92 of 100 (5.17 and 5.12 s), for 65 ms 96 and 95 (5.21 and
    5.35 s)."""
    return REPLAN_BEFORE_LINE_S + LINE_WAIT_S if latency == "measured" else float(latency)


START_CLEARANCE = 0.02  # m the replan's start keeps from the real parts when its margin shrinks
MIN_SAFETY = 0.05  # m: the margin never shrinks below this (about the Crazyflie's own radius)


def replan_world(known: Track, points: np.ndarray) -> World:
    """The nominal world of what is known, with the safety margin. When one of `points` (the
    reference, the remaining legs' ends) is already inside it (an object seen late, nearer than
    the margin, or a seen pole beside a gate still at its nominal pose), the margin shrinks for
    this replan to what those points keep from the real parts, less `START_CLEARANCE`, but not
    below `MIN_SAFETY` (then the replan fails: nothing safe is left)."""
    from collision.parts import track_parts
    from planners.motion.clearance import part_distances

    world = World.from_track(known.nominal())
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    inside = [p for p in points if world.point_collides(p)]
    if not inside:
        return world
    clear = float(part_distances(np.array(inside), track_parts(known, inflated=False)).min())
    safety = max(MIN_SAFETY, min(known.margins.safety, clear - START_CLEARANCE))
    return World.from_track(replace(known, margins=type(known.margins)(safety, cover=False)))


PLAN_AHEAD_S = 0.03  # s: the shortest look-ahead; the replan's start is this far down the old line
RETRY_TRIES = 3  # replans in a row that found nothing, each flown on and asked again
LINE_ASKS = 3  # replans in a row that flew the spline for the line, each asking for it again
LINE_AGAIN = "the line again"  # the trigger of a replan asking for the line after the spline
JOIN_TRIES = 4  # blends chosen at most this often per replan, each for the latency so far


class Replanner:
    """Turns observations into replans during the flight's track phase (`step`).

    A replan starts where the old reference will be when the new trajectory takes over (the
    moment of the observation plus the expected latency, rounded up to control steps: the last
    replan's latency, at least `PLAN_AHEAD_S`), not where it was when the replan was asked for.
    Started at the observation, the new line begins a latency behind the drone, and the blend
    from the old line to it cuts across: when the two pass a pole on different sides (a moved
    gate turns the route around it) the blended reference runs through the pole. Started ahead,
    the two coincide where they meet; only a latency beyond the estimate leaves a gap to blend.
    """

    def __init__(
        self,
        nominal: Track,
        true: Track,
        plan: PlanSettings,
        limits: TrajectorySettings,
        ctrl_freq: int,
        latency: str | float = "measured",
        run_out: bool = False,
        flown=None,
    ) -> None:
        self.sensing = Sensing(nominal, true)
        # the legs' paths flown now (the race plan's, then each replan's): a replan keeps those
        # of its legs still free, so the line's route stays (`planners.replan.replan_rest`)
        self.leg_paths = plan_leg_paths(flown) if flown is not None else ()
        self.plan, self.limits, self.ctrl_freq = plan, limits, ctrl_freq
        self.fixed = None if latency == "measured" else float(latency)
        self.zone_latency = zone_latency(latency)
        self.run_out = run_out  # replans run on past the last gate, as the first trajectory
        self.racing = None  # the racing line's vehicle limits, for time-optimal replans
        if limits.method == "time-optimal":
            from experiments.flight.limits import racing_options

            self.racing = racing_options()
        self.records: list[Replan] = []
        # the last line's pass windows (gate id, x, y, z) and the gates seen when it was made:
        # the next re-solve starts with them (moved with a gate seen since)
        self.anchors: tuple = ()
        self.anchors_seen: frozenset = frozenset()
        self.pending: list[tuple[str, float]] = []
        self.busy_until = -np.inf  # track-clock time the last replan takes over
        self.later: Later | None = None  # the last replan's line still being made
        self.failed = 0  # replans in a row that found nothing
        self.last_latency_s = 0.0  # the latency of the last replan that planned
        self.line_asks = 0  # replans in a row that flew the spline for the line (time-optimal)

    def ahead_s(self) -> float:
        """The look-ahead of the next replan: its expected wait for the planner (the last
        replan's that planned: one deferred past a gate planned nothing)."""
        return wait_steps(max(PLAN_AHEAD_S, self.last_latency_s), self.ctrl_freq) / self.ctrl_freq

    def step(self, t: float, phase: str, pos: np.ndarray, track_start: float, traj):
        """Observe at flight time `t`; (new trajectory or None, failure text or "")."""
        seen = self.sensing.observe(pos, t)
        if seen:  # a replan for what was seen asks for the line too
            self.pending = [p for p in self.pending if p[0] != LINE_AGAIN] + seen
        local = t - track_start
        if self.pending:  # made for what was known then: not for what was seen since
            self.later = None
        if phase == "track" and self.later is not None and local >= self.later.ready_s:
            return self._take_later(t, local, traj), ""
        if phase != "track" or not self.pending or local < self.busy_until:
            return None, ""
        start = local + self.ahead_s()  # on the old trajectory's clock
        known = self.sensing.known()
        w0 = time.perf_counter()
        next_gate = gates_behind(traj, start, known)  # part of the replan: in its latency
        # approach points a seen object blocks are moved off it first (along the gate's
        # normal, else the nearest free point): only what is still blocked shrinks the margin
        all_legs = free_approaches(
            known,
            race_legs(known, self.plan.approach),
            next_gate,
            World.from_track(known.nominal()),
        )
        legs = all_legs[next_gate:]
        ends = (
            [traj.states(start)[0][0]]
            + [leg.goal for leg in legs]
            + [leg.start for leg in legs[1:]]
        )
        world = replan_world(known, np.array(ends))
        limits, racing = self.limits, self.racing
        if racing is not None:  # slow where a gate not yet seen may be seen: still correctable
            unseen = self.sensing.unseen_uncertain(known.order[next_gate:])
            racing = zoned_racing(racing, known, unseen, self.zone_latency, limits.a_max)
            racing = replace(racing, anchors=self._anchors(traj))
        # inside a gate, where what flies holds until past it: nothing is planned now, the line
        # is re-solved there (`_past_gate`; a replan from inside the frame flies the spline)
        past = kept = shifted = None
        if (
            self.racing is not None
            and next_gate + 1 < len(known.order)
            and gate_lead(known, all_legs, next_gate, ends[0], world, self.plan.approach)
            is not None
        ):
            past = self._past_gate(traj, local, start, known.order[next_gate], known, world)
        if past is not None:
            kept = traj
            res = ReplanResult(
                None,
                0,
                line_fallback="inside a gate: the current trajectory flies on through it, "
                "the line re-solved past it",
            )
        else:
            res = replan_rest(
                known,
                world,
                self.plan,
                limits,
                traj,
                start,
                next_gate,
                len(self.records),
                legs=all_legs,
                racing=racing,
                # a fixed latency flies the same on any machine: no deadline read off the clock
                line_wait_s=LINE_WAIT_S if self.fixed is None else None,
                flight=InFlight(self.run_out, self.leg_paths),
            )
        ready = None if res.later is None else local + res.later_at - w0  # all is the computer's
        held = False
        if res.trajectory is not None and self.racing is not None:
            rest = replace(known, order=known.order[next_gate:])
            slower = start + res.trajectory.lap_duration >= traj.lap_duration
            if res.line_fallback:
                # the line asked for, the spline offered: the current line moved onto the gates
                # just seen, or as it is, flies on if it still can (free of what is known now,
                # through the gates' true openings, within the vehicle)
                shifted = self._shifted(traj, start, next_gate, known)
                if shifted is not None and not (
                    still_flies(shifted, start, rest, world)
                    and within_vehicle(shifted, start, self.racing)
                ):
                    shifted = None
            if (
                shifted is None
                and (res.line_fallback or slower)
                and still_flies(traj, start, rest, world)
            ):
                kept = traj  # a trajectory that still flies is not traded for a slower one
            held = (
                shifted is None
                and kept is None
                and bool(res.line_fallback)
                and res.later is not None
                and holds_until(traj, local, ready + BLEND_S, known.order[next_gate], known, world)
            )
            if held:  # the line is late, not lost: what flies now does until it is done
                res = replace(
                    res,
                    trajectory=None,
                    line_fallback=f"{res.line_fallback}; the current trajectory flies on until "
                    "it is done",
                )
                kept = traj
            elif shifted is not None or kept is not None:
                how = "moved onto the gates seen" if shifted is not None else "kept"
                why = res.line_fallback or "the new line is no faster"
                res = replace(
                    res,
                    trajectory=None,
                    line_fallback=f"{why}; the current trajectory flies on, {how}",
                )
        unwaited = res.unwaited_s  # the line's time past the deadline: the flight never waits
        joined, wait = None, 0.0
        # the blend is chosen once its start is known; choosing it takes time too, so on a
        # loaded machine (a choice slower than a control step) the wait would grow for ever:
        # the last try allows one more step for itself
        for attempt in range(JOIN_TRIES if res.trajectory is not None else 0):
            latency = self.fixed if self.fixed is not None else time.perf_counter() - w0 - unwaited
            w = wait_steps(latency, self.ctrl_freq) / self.ctrl_freq
            if joined is not None and w <= wait:
                break
            wait = w + (1 / self.ctrl_freq if attempt == JOIN_TRIES - 1 else 0.0)
            joined = free_join(
                traj, res.trajectory, start, max(start, local + wait), next_gate, world
            )
        measured = time.perf_counter() - w0
        latency = self.fixed if self.fixed is not None else measured - unwaited
        wait = max(wait, wait_steps(latency, self.ctrl_freq) / self.ctrl_freq)
        trigger = ", ".join(name for name, _ in self.pending)
        # a replan that found nothing (a leg the planner's budget did not solve) is asked again
        # while what flies stays free until another could take over (its blend is chosen free
        # then): a flight computer does not give up on one try (a new seed each time:
        # `planners.replan` seeds from its index)
        retry = (
            bool(res.failure)
            and self.failed < RETRY_TRIES
            and _free_points(traj, local, start + self.ahead_s(), world) is not None
        )
        self.failed = self.failed + 1 if res.failure else 0
        failure = res.failure
        if retry:
            failure, kept = f"{failure}; the current trajectory flies on, asked again", traj
        self.records.append(
            Replan(
                t,
                trigger,
                self.pending[0][1],
                latency,
                wait,
                res.legs,
                failure,
                measured,
                "measured" if self.fixed is None else "fixed",
                "shifted"
                if shifted is not None
                else "kept"
                if kept is not None
                else _method(res, self.limits.method),
                res.line_fallback,
            )
        )
        if past is not None:  # seen again there: what was seen is still to be planned for
            self.busy_until = past
            return None, ""
        self.last_latency_s = latency
        if retry:
            return None, ""
        self.pending = []
        spline = (
            self.racing is not None
            and res.trajectory is not None
            and res.trajectory.method != "time-optimal"
        )
        self.line_asks = self.line_asks + 1 if spline else 0
        if res.later is not None:  # the flight computer goes on: it takes over when it is done
            self.later = Later(res.later, start, next_gate, world, ready, held)
        if res.failure:
            return None, f"{res.failure} (replan at t={t:.2f} s {cause(trigger)})"
        if shifted is not None:
            self.busy_until = start
            return shifted, ""
        if res.trajectory is None:
            return None, ""
        self.leg_paths = tuple(res.leg_paths) + tuple(self.leg_paths)
        if res.trajectory.method == "time-optimal":
            self._keep_anchors(res.trajectory)
        self.busy_until = joined.t_switch
        # the spline flown for a line that was not made (and none still being made): the line is
        # asked for again once the spline takes over (a second faster, where it is made; lsy
        # level 2, fixed 0.05 s, 100 trials of seeds 0 and 1: 4.531 -> 4.482 s and 4.655 ->
        # 4.629 s, 98 -> 97 and 96 -> 96 of 100; asked once its blend is done: 4.536 / 4.651 s)
        if spline and res.later is None and self.line_asks <= LINE_ASKS:
            self.pending = [(LINE_AGAIN, 0.0)]
        return joined, ""

    def _past_gate(self, traj, local: float, start: float, gate_id: int, track: Track,
                   world: World) -> float | None:  # fmt: skip
        """When `traj`'s reference (its own clock) is past gate `gate_id`'s plane, a control
        step on, if it is free in `world` from `local` until a replan begun then could take
        over (its look-ahead, and a blend); else None. A replan from inside a gate flies the
        spline through it, and the spline is the slower by a second (lsy level 2, pole 2 seen
        in gate 1); a replan from just past the gate re-solves the line."""
        gate = track.gate(gate_id)
        c, n = np.asarray(gate.center, dtype=float), np.asarray(gate.normal, dtype=float)
        t = np.append(np.arange(start, traj.lap_duration, _kept_step_s(traj)), traj.lap_duration)
        side = (traj.states(t)[0] - c) @ n
        crossed = np.nonzero(np.sign(side) != np.sign(side[0]))[0]
        if len(crossed) == 0 or side[0] == 0:
            return None
        past = float(t[crossed[0]]) + 1.0 / self.ctrl_freq
        free = _free_points(traj, local, past + self.ahead_s() + BLEND_S, world) is not None
        return past if free else None

    def _take_later(self, t: float, local: float, traj):
        """The last replan's line done after its wait, joined from now (or from its start, or
        from its replan's own take-over, if later) if what flies was held for it, or if it is
        faster than what flies, within `LATER_GAP_M` of it and its whole blend free; else None.
        Its replan's record says when."""
        later, self.later = self.later, None
        slower = later.start + later.line.lap_duration >= traj.lap_duration - LATER_GAIN_S
        if slower and not later.held:
            return None
        # not before the line's start, nor before its replan's own trajectory takes over
        switch = max(local, later.start, self.busy_until)
        if not later.held:  # a choice, not a need: only where the two are close (cheap: first)
            (p_old,), _, _ = traj.states(switch)
            (p_new,), _, _ = later.line.states(switch - later.start)
            if float(np.linalg.norm(p_new - p_old)) > LATER_GAP_M:
                return None
        joined = free_join(traj, later.line, later.start, switch, later.next_gate, later.world)
        if not later.held and joined.blend < BLEND_S:  # and where the whole blend is free
            return None
        self.records[-1] = replace(self.records[-1], later_s=t + switch - local)
        self._keep_anchors(later.line)
        self.busy_until = joined.t_switch
        return joined

    def _keep_anchors(self, line) -> None:
        self.anchors = tuple((line.info or {}).get("passes", ()))
        self.anchors_seen = frozenset(n for n in self.sensing.seen if n.startswith("gate "))

    def _anchors(self, traj) -> tuple:
        """The anchors of the next re-solve: the last line's pass windows (the first
        trajectory's until a replan made one), those near a gate seen since moved with it."""
        if not self.records and not self.anchors:
            first = getattr(traj, "first", traj)
            if getattr(first, "method", "") == "time-optimal":
                self._keep_anchors(first)
                self.anchors_seen = frozenset()
        index = {g.id: i for i, g in enumerate(self.sensing.nominal.gates)}
        out = []
        for gid, *xyz in self.anchors:
            point = np.asarray(xyz, dtype=float)
            i = index[gid]
            nominal = self.sensing.nominal.gates[i]
            name = f"gate {gid}"
            near = np.linalg.norm(point - np.asarray(nominal.center)) < ANCHOR_MOVE_M
            if near and name in self.sensing.seen and name not in self.anchors_seen:
                point = rigid_move(point, nominal, self.sensing.gates[i])
            out.append((gid, *(float(x) for x in point)))
        return tuple(out)

    def _shifted(self, traj, start: float, next_gate: int, known: Track):
        """`traj` moved onto every gate of this replan's trigger that it crosses still to come
        (`experiments.flight.shifted`), or None if there is none to move onto."""
        from experiments.flight.shifted import shifted_onto

        order = list(known.order)
        out = traj
        for name, _ in self.pending:
            if not name.startswith("gate "):
                continue
            gid = int(name.split()[-1])
            k = order.index(gid)
            if k < next_gate:
                continue
            i = [g.id for g in self.sensing.nominal.gates].index(gid)
            moved = shifted_onto(out, k, self.sensing.nominal.gates[i], known.gates[i], start)
            if moved is not None:
                out = moved
        return out if out is not traj else None


@dataclass(frozen=True)
class Later:
    """A replan's racing line done after its wait: from `start` (the old trajectory's clock)
    through the race order's gates from `next_gate`, checked in `world`, ready at `ready_s`
    (track clock). `held`: the trajectory flown meanwhile is the old one, held only until
    this line is done (it misses a gate seen since): the line takes over, faster or not."""

    line: Trajectory
    start: float
    next_gate: int
    world: World
    ready_s: float
    held: bool = False


LATER_GAIN_S = 0.01  # s of lap a line done after the wait must save to take over
# m the two references may be apart where such a line takes over (with the whole `BLEND_S`
# free): a line 125 ms late, 7 cm from the spline flown meanwhile, blended in over 0.15 s, put
# the drone into gate 1's bar (lsy level 2); the median gap is 1 cm, 3 cm at p90
LATER_GAP_M = 0.04


ANCHOR_MOVE_M = 0.6  # m: anchors this near a gate seen since move with it (its entry's repairs)


def rigid_move(point: np.ndarray, nominal, true) -> np.ndarray:
    """`point` moved with gate `nominal` onto its true pose `true` (offset, turn about the
    vertical through its centre)."""
    turn = true.yaw - nominal.yaw
    c, s = np.cos(turn), np.sin(turn)
    d = np.asarray(point, dtype=float) - np.asarray(nominal.center, dtype=float)
    d = np.array([c * d[0] - s * d[1], s * d[0] + c * d[1], d[2]])
    return np.asarray(true.center, dtype=float) + d


def plan_leg_paths(plan) -> tuple:
    """The race plan's path cut into its legs' paths (start or a gate's exit to the next
    gate's entry)."""
    rows = np.asarray(plan.waypoints, dtype=float)
    out, start = [], 0
    for entry, exit_ in plan.gate_segments:
        out.append(rows[start : entry + 1])
        start = exit_
    return tuple(out)


KEPT_STEP_M = 0.01  # m between the checked points of a trajectory kept after a replan


def _kept_step_s(traj) -> float:
    """Seconds between a reference's checked points: `KEPT_STEP_M` apart at its speed limit."""
    return KEPT_STEP_M / max(float(getattr(traj, "v_max", 4.0)), 0.1)


# m a kept trajectory goes through each gate still to come on both sides of its plane: a line
# planned through a gate's nominal pose that turns back there crossed the true plane, 12 cm
# further, by 7 mm, and the drone, 2-3 cm behind its reference, turned back short of it (lsy
# level 2, gate 3: missed)
KEPT_PASS_M = 0.05


def still_flies(traj, start: float, rest: Track, world: World) -> bool:
    """Does `traj` from `start` (its own clock) on stay free in `world` and cross the gates of
    `rest.order` (true poses where seen) in order, each through its opening `KEPT_PASS_M`
    before and after its plane?"""
    if not rest.order:
        return False
    t = np.arange(start, traj.duration, _kept_step_s(traj))
    if len(t) < 2:
        return False
    pts = traj.states(t)[0]
    if world.segments_collide(pts[:-1], pts[1:]).any():
        return False
    from collision.gates import gates_passed

    order = list(rest.order)
    for depth in (0.0, -KEPT_PASS_M, KEPT_PASS_M):
        gates = tuple(
            replace(g, center=tuple(float(x) for x in np.asarray(g.center) + depth * g.normal))
            for g in rest.gates
        )
        if gates_passed(pts, replace(rest, gates=gates)) != order:
            return False
    return True


def holds_until(traj, t0: float, t1: float, gate_id: int, track: Track, world: World) -> bool:
    """Does `traj` from `t0` to `t1` (its own clock) stay free in `world` and short of gate
    `gate_id`'s plane (as `track` knows it now)? Then it may fly on while a late line is still
    being made, instead of the spline: a spline that parts from a fast line (slower, another
    way round) is blended in sharply, and the drone, behind it, hit the gate it was seen for
    (lsy level 2, gate 2's bottom bar)."""
    pts = _free_points(traj, t0, t1, world)
    if pts is None:
        return False
    gate = track.gate(gate_id)
    side = (pts - np.asarray(gate.center, dtype=float)) @ np.asarray(gate.normal, dtype=float)
    return bool((np.sign(side) == np.sign(side[0])).all() and side[0] != 0)


def _free_points(traj, t0: float, t1: float, world: World) -> np.ndarray | None:
    """`traj`'s reference from `t0` to `t1` (its own clock), `KEPT_STEP_M` apart, if the
    polyline through them is free in `world`; else None."""
    t = np.append(np.arange(t0, t1, _kept_step_s(traj)), t1)
    pts = traj.states(t)[0]
    return None if world.segments_collide(pts[:-1], pts[1:]).any() else pts


def gates_behind(traj, start: float, track: Track) -> int:
    """How many gates of `track.order` (as known now) `traj`'s reference has crossed in order by
    `start` (its own clock). Not its `gate_times`: those are of the gates it was planned
    through, and a trajectory kept after a gate was seen elsewhere still has the nominal
    gate's time (lsy level 2: the nominal gate 3 crossed 0.1 s before the true one, the replan
    that followed went on to gate 4 and turned back short of gate 3: missed)."""
    t = np.append(np.arange(0.0, start, _kept_step_s(traj)), start)
    from collision.gates import gates_passed

    return len(gates_passed(traj.states(t)[0], track))


def _method(res, asked: str) -> str:
    """What a replan's new trajectory is: the racing line, or the spline (asked, or fallen
    back to)."""
    if res.trajectory is None:
        return ""
    return "time-optimal" if asked == "time-optimal" and not res.line_fallback else "spline"


BLENDS_S = (BLEND_S, 0.15, 0.08, 0.04)  # blend lengths tried, longest (gentlest) first
BLEND_CHECK_S = 0.005  # s between the blended reference's checked points


def free_join(
    old, new, start: float, switch: float, first_gate: int, world: World
) -> JoinedTrajectory:
    """`new` joined to `old` with the longest blend in `BLENDS_S` whose blended positions are
    free in `world`. Both lines are free, but a blend is a mix of the two: where they part
    (around a pole on different sides, or at different speeds along one side) a long blend runs
    the reference between them, into what they both avoid; a shorter one leaves the old line
    sooner, while the two are still close. The shortest is used when none is free."""
    for blend in BLENDS_S:
        joined = JoinedTrajectory(old, new, start, switch, first_gate, blend)
        t = np.arange(switch, switch + blend + BLEND_CHECK_S, BLEND_CHECK_S)
        pts = joined.states(t)[0]
        if not world.segments_collide(pts[:-1], pts[1:]).any():
            return joined
    return joined
