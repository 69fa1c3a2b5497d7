"""Fly a trajectory in PyBullet: takeoff, full-state tracking, land; and judge the flight.

One control step per 1/ctrl_freq: read the state, record a row, send the next full-state
setpoint to the position loop. Between control steps the attitude loop and the physics run at
pyb_freq. Success means every gate of the order passed in order through its opening (the
contract's rule on the positions of every physics step), no contact with any gate part or pole
at any time nor with the ground between the end of takeoff and the start of landing, the drone's
centre inside the arena throughout, and landed (low, slow and upright at the end).

A failed flight is named by its first failing event in time (a contact, leaving the arena,
losing control, a replan that found nothing, a gate missed: when the reference crossed it, or
not landing: the end); the later ones follow it in `failures` and in the failure's text.

A true track's drawn conditions are flown: each control step draws (from the trial's noise
seed) the force / torque disturbance and the action noise, on the setpoint sent to the
position loop or on the rotors' thrusts (`collision.track.VehicleBounds`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from collision.parts import track_parts
from collision.track import Track
from collision.world import World
from experiments.flight.control import Gains, GeometricController
from experiments.flight.detect import ContactLog, gate_passes
from experiments.flight.limits import racing_options
from experiments.flight.model import load_params
from experiments.flight.schedule import Schedule
from experiments.flight.settings import FlightSettings
from experiments.flight.sim import GROUND, Simulator
from experiments.settings import validate
from planners.finite import finite
from planners.motion.clearance import part_distances
from planners.motion.curve import Trajectory
from planners.motion.trajectory import build_trajectory

ABORT_TILT = math.radians(120.0)  # flipped: nothing left to fly
ABORT_OUTSIDE = 0.5  # metres beyond the arena: gone
MISS_GRACE_S = 0.3  # s the drone may trail its reference through a gate before it missed it


@dataclass(frozen=True)
class FlightResult:
    """What happened in one flight (`to_dict()`: the `--json` summary, without the states)."""

    success: bool
    gates_passed: list[int]
    order: list[int]
    collisions: list[dict]
    landed: bool  # a controlled landing: low, slow and upright at the end, and no crash
    crashed: bool  # touched a gate part, a pole or (between takeoff and landing) the ground
    left_arena: bool
    lap_time_s: float | None
    flight_time_s: float
    planned_duration_s: float
    planned_lap_s: float
    max_tracking_error_m: float
    mean_tracking_error_m: float
    min_clearance_m: float
    flown_clearance_m: float
    gate_offsets_m: list[float]
    gate_times_s: list[float]
    saturation_fraction: float
    failure: str
    states: pd.DataFrame
    trajectory: Trajectory
    settings: FlightSettings
    replans: tuple = ()  # experiments.flight.sensing.Replan, in flight order
    failures: tuple[str, ...] = ()  # every failing event, first (the failure's cause) first
    # lsy's race clock: from the first control step (on the ground) to the last gate crossed
    race_time_s: float | None = None

    def to_dict(self) -> dict:
        return flight_to_dict(self)

    @property
    def max_replan_latency_s(self) -> float | None:
        return max((r.latency_s for r in self.replans), default=None)


def fly_plan(plan, world: World, settings: FlightSettings | None = None) -> FlightResult:
    """Build the verified trajectory along `plan` and fly it."""
    settings = settings or FlightSettings()
    settings.check()
    if settings.from_ground:  # lsy's clock: from rest on the ground, on past the last gate
        from planners.motion.racing_ground import lsy_plan

        plan = lsy_plan(plan, world)
    traj = build_trajectory(plan, world, settings, racing=racing_options())
    return fly_trajectory(traj, plan.track, settings)


def fly_trajectory(
    traj: Trajectory,
    track: Track,
    settings: FlightSettings | None = None,
    *,
    replanner=None,
    **overrides,
) -> FlightResult:
    """Fly `traj` over `track` (the true track) and report what happened; `overrides` are
    FlightSettings fields (`gui=True`, `video="lap.gif"`), checked like any setting.
    `replanner` (`experiments.flight.sensing.Replanner`) observes and replans in flight."""
    if overrides or settings is None:
        base = settings.model_dump(exclude_unset=True) if settings is not None else {}
        settings = validate(FlightSettings, {**base, **overrides}, "fly")
    settings.check()
    params = load_params()
    sim = Simulator(
        track,
        params,
        settings.pyb_freq,
        gui=settings.gui,
        drag=settings.drag,
        ground_effect=settings.ground_effect,
    )
    try:
        return _fly(sim, params, traj, track, settings, replanner)
    finally:
        sim.close()


def _fly(sim: Simulator, params, traj: Trajectory, track: Track, s: FlightSettings, replanner=None):
    ctrl = GeometricController(params, Gains())
    sched = Schedule.from_settings(np.asarray(track.start_pos, dtype=float), traj, s)
    sub = s.pyb_freq // s.ctrl_freq
    dt_ctrl, dt_phys = 1.0 / s.ctrl_freq, 1.0 / s.pyb_freq
    n_ctrl = int(math.ceil(sched.duration * s.ctrl_freq))
    t_airborne = sched.phase("takeoff").end
    t_landing = sched.phase("land").start
    hover_drag = (
        4
        * params.hover_rpm
        * 2
        * math.pi
        / 60
        * np.array([params.drag_xy, params.drag_xy, params.drag_z])
        if s.drag
        else np.zeros(3)
    )
    frame_every = max(1, int(round(s.pyb_freq / s.video_fps))) if s.video else 0
    frames: list[np.ndarray] = []
    rows: list[tuple] = []
    hi_pos, hi_t = [], []
    contacts = ContactLog.empty()
    saturated_steps = 0
    left, failure = False, ""
    events: list[tuple[float, str]] = []  # (time, failing event) as they happen
    noise = _Disturbances(track.conditions)
    lifted = False
    step = 0
    wall0 = time.perf_counter()
    k = -1
    while k + 1 < n_ctrl:
        k += 1
        t = k * dt_ctrl
        phase, (rp, rv, ra, ryaw) = sched.reference(t)
        if s.acc_preview > 0:  # the attitude loop needs time to tilt: ask for it early
            ra = sched.reference(t + s.acc_preview)[1][2]
        st = sim.state()
        if replanner is not None:
            new, why = replanner.step(t, phase, st.pos, sched.phase("track").start, sched.traj)
            if why:
                events.append((t, why))
                break
            if new is not None:  # takes over later: this step's reference is unchanged
                sched.set_trajectory(new)
                n_ctrl = int(math.ceil(sched.duration * s.ctrl_freq))
                t_landing = sched.phase("land").start
        roll, pitch, yaw = _euler(st.rot)
        rows.append(
            (
                t,
                phase,
                *st.pos,
                *st.vel,
                roll,
                pitch,
                yaw,
                *rp,
                *rv,
                float(np.linalg.norm(st.pos - rp)),
            )
        )
        if noise.active:  # drawn every step; on the ground, motors off, nothing pushes
            rp, rv, ra, ryaw = noise.step(sim, rp, rv, ra, ryaw, on=phase != "off")
        if phase in ("takeoff", "hover", "track", "hold", "land"):
            ra_ff = ra + hover_drag * rv / params.mass
            ctrl.position_update(
                st.pos,
                st.vel,
                rp,
                rv,
                ra_ff,
                ryaw,
                dt_ctrl,
                integrate=phase in ("hover", "track", "hold"),
            )
        for _ in range(sub):
            if phase == "off":
                rpm, sat = np.zeros(4), False
            else:
                rpm, sat = ctrl.attitude_update(st.rot, st.omega)
            saturated_steps += bool(sat and phase == "track")
            sim.step(rpm, st)
            step += 1
            tp = step * dt_phys
            st = sim.state()
            hi_pos.append(st.pos)
            hi_t.append(tp)
            names = sim.contacts()
            lifted = lifted or GROUND not in names  # a ground start: resting until it lifts
            if not (lifted and t_airborne <= tp < t_landing):
                names.discard(GROUND)
            contacts.update(tp, names)
            if not left and not track.arena.contains(st.pos):
                left = True
                events.append((tp, f"left the arena at t={tp:.2f} s"))
            if frame_every and step % frame_every == 0:
                frames.append(_frame(sim, track, st.pos, s))
        tilt = math.acos(max(-1.0, min(1.0, st.rot[2, 2])))
        if tilt > ABORT_TILT or not track.arena.contains(st.pos, ABORT_OUTSIDE):
            failure = "lost control"
            events.append((t, f"lost control at t={t:.2f} s (flipped or far outside)"))
            break
        if s.gui:
            time.sleep(max(0.0, (k + 1) * dt_ctrl - (time.perf_counter() - wall0)))
    if s.video:
        from experiments.flight.video import save_video

        save_video(frames, s.video, s.video_fps)
    replans = tuple(replanner.records) if replanner is not None else ()
    log = FlightLog(
        rows,
        np.array(hi_pos),
        np.array(hi_t),
        contacts,
        left,
        failure,
        saturated_steps,
        sub,
        replans,
        tuple(events),
    )
    return _judge(log, sched, sched.traj, track, s)


class _Disturbances:
    """The per-control-step draws of a true track's conditions: force and torque on the
    body, and normal noise on the commands (setpoint or rotor thrusts). Every step draws the
    same count of numbers, so a (seed, trial) flies the same whatever the phase."""

    def __init__(self, cond) -> None:
        self.cond = cond
        self.active = cond is not None and (
            cond.action_noise > 0
            or np.any(np.asarray(cond.force))
            or np.any(np.asarray(cond.torque))
        )
        self.rng = np.random.default_rng(cond.noise_seed if cond is not None else 0)

    def step(self, sim: Simulator, rp, rv, ra, ryaw, on: bool = True):
        c, rng = self.cond, self.rng
        force = rng.uniform(c.force[0], c.force[1])
        torque = rng.uniform(c.torque[0], c.torque[1])
        n = rng.normal(0.0, 1.0, 10) * c.action_noise
        if not on:
            sim.disturb(np.zeros(3), np.zeros(3), np.zeros(4))
            return rp, rv, ra, ryaw
        thrust_noise = np.zeros(4)
        if c.action_noise_on == "thrust":
            thrust_noise = n[:4]
        else:
            rp, rv, ra, ryaw = rp + n[:3], rv + n[3:6], ra + n[6:9], ryaw + n[9]
        redraw = None
        if c.disturb_every == "physics":  # lsy: a fresh push at every physics step
            redraw = self._redraw
        sim.disturb(force, torque, thrust_noise, redraw)
        return rp, rv, ra, ryaw

    def _redraw(self) -> tuple[np.ndarray, np.ndarray]:
        c = self.cond
        return self.rng.uniform(c.force[0], c.force[1]), self.rng.uniform(c.torque[0], c.torque[1])


def _first_failure(events: list[tuple[float, str]]) -> tuple[str, tuple[str, ...]]:
    """(failure text, every failing event in time order): the earliest names the failure,
    the others follow it."""
    ordered = [text for _, text in sorted(events, key=lambda e: e[0])]
    if not ordered:
        return "", ()
    first = ordered[0]
    if len(ordered) > 1:
        first += f" (then: {'; '.join(ordered[1:])})"
    return first, tuple(ordered)


@dataclass(frozen=True)
class FlightLog:
    """What a simulator recorded of one flight, for `_judge` (PyBullet's loop and crazyflow's
    both fill one): the control-step rows, every physics step's position and time, the
    contacts, whether it left the arena, an abort (`failure`), the saturated tracking steps,
    physics steps per control step, replans and the failing events as they happened."""

    rows: list[tuple]
    pos: np.ndarray  # (S, 3) at every physics step
    times: np.ndarray  # (S,) seconds
    contacts: ContactLog
    left: bool
    failure: str
    saturated_steps: int
    sub: int
    replans: tuple = ()
    events: tuple = ()


def _judge(
    log: FlightLog, sched: Schedule, traj: Trajectory, track: Track, s: FlightSettings
) -> FlightResult:
    """The flight's `FlightResult`, by the contract's rules (see the module docstring)."""
    rows, hi_pos, hi_t, contacts = log.rows, log.pos, log.times, log.contacts
    left, failure, saturated_steps, sub = log.left, log.failure, log.saturated_steps, log.sub
    replans = log.replans
    cols = [
        "t",
        "phase",
        "x",
        "y",
        "z",
        "vx",
        "vy",
        "vz",
        "roll",
        "pitch",
        "yaw",
        "ref_x",
        "ref_y",
        "ref_z",
        "ref_vx",
        "ref_vy",
        "ref_vz",
        "error",
    ]
    states = pd.DataFrame(rows, columns=cols)
    passes = gate_passes(hi_pos, hi_t, track)
    order = list(track.order)
    passed = [g.gate_id for g in passes]
    t_track = sched.phase("track").start
    lap = passes[-1].time_s - t_track if passed == order and passes else None
    tracking = states[states.phase == "track"]
    final = states.iloc[-1]
    speed = math.sqrt(final.vx**2 + final.vy**2 + final.vz**2)
    last = sim_end_state(hi_pos, hi_t)
    # A crash (contact with a part or the ground in flight, or lost control) ends on the
    # ground too, maybe upright and still: that is not a landing.
    crashed = bool(contacts.events) or failure == "lost control"
    landed = bool(
        not crashed
        and last is not None
        and last[2] < 0.1
        and speed < 0.25
        and abs(final.roll) < 0.5
        and abs(final.pitch) < 0.5
        and final.t >= sched.phase("off").start - 1e-9
    )
    airborne = (hi_t >= sched.phase("takeoff").end) & (hi_t < sched.phase("land").start)
    real = track_parts(track, inflated=False)
    flown_clear = (
        float(part_distances(hi_pos[airborne][::4], real).min()) if airborne.any() else float("nan")
    )
    events = list(log.events)
    end = float(hi_t[-1]) if len(hi_t) else 0.0
    for c in contacts.events:
        events.append((c["time_s"], f"collided with {c['body']} at t={c['time_s']:.2f} s"))
    if passed != order:
        missing = order[len(passed)]
        # when the reference crossed it (the flight's end if it never did)
        planned = list(getattr(traj, "gate_times", ()))
        when = t_track + planned[len(passed)] if len(passed) < len(planned) else end
        when += MISS_GRACE_S  # the drone trails its reference: a flight cut just after the
        # reference crossed the gate (a replan that found nothing) did not miss it first
        events.append((min(when, end), f"missed gate {missing} (passed {passed} of {order})"))
    if not landed and not crashed:
        events.append((end, "did not land"))
    failure, failures = _first_failure(events)
    success = passed == order and not contacts.events and landed and not left
    n_track = max(1, len(tracking) * sub)
    return FlightResult(
        success=bool(success and not failure),
        gates_passed=passed,
        order=order,
        collisions=list(contacts.events),
        landed=landed,
        crashed=crashed,
        left_arena=left,
        lap_time_s=lap,
        # from the takeoff command until the motors stop after landing (or the flight ended)
        flight_time_s=min(float(hi_t[-1]), sched.phase("land").end) if len(hi_t) else 0.0,
        planned_duration_s=traj.duration,
        planned_lap_s=traj.lap_duration,
        max_tracking_error_m=float(tracking.error.max()) if len(tracking) else float("nan"),
        mean_tracking_error_m=float(tracking.error.mean()) if len(tracking) else float("nan"),
        min_clearance_m=traj.min_clearance_m,
        flown_clearance_m=flown_clear,
        gate_offsets_m=[g.offset_m for g in passes],
        gate_times_s=[g.time_s - t_track for g in passes],
        saturation_fraction=saturated_steps / n_track,
        failure=failure,
        states=states,
        trajectory=traj,
        settings=s,
        replans=replans,
        failures=failures,
        race_time_s=passes[-1].time_s if passed == order and passes else None,
    )


def sim_end_state(hi_pos: np.ndarray, hi_t: np.ndarray):
    return hi_pos[-1] if len(hi_pos) else None


def _euler(rot: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (ZYX) of a rotation matrix."""
    pitch = -math.asin(max(-1.0, min(1.0, rot[2, 0])))
    roll = math.atan2(rot[2, 1], rot[2, 2])
    yaw = math.atan2(rot[1, 0], rot[0, 0])
    return roll, pitch, yaw


def _frame(sim: Simulator, track: Track, pos: np.ndarray, s: FlightSettings) -> np.ndarray:
    if s.video_camera == "chase":
        return sim.render(s.video_width, s.video_height, pos, 1.6, 35.0, -30.0)
    lo, hi = np.asarray(track.arena.low), np.asarray(track.arena.high)
    centre = 0.5 * (lo + hi)
    centre[2] = 0.6
    span = float(np.max(hi[:2] - lo[:2]))
    target = 0.6 * centre + 0.4 * pos
    return sim.render(s.video_width, s.video_height, target, 0.9 * span, 35.0, -40.0)


def _rounded(x):
    x = finite(x)
    return None if x is None else round(float(x), 6)


def flight_to_dict(result: FlightResult) -> dict:
    """The `gateplan fly --json` keys (everything but the states)."""
    s = result.settings
    tr = result.trajectory
    return {
        "success": bool(result.success),
        "gates_passed": list(result.gates_passed),
        "order": list(result.order),
        "collisions": list(result.collisions),
        "landed": bool(result.landed),
        "crashed": bool(result.crashed),
        "left_arena": bool(result.left_arena),
        "lap_time_s": _rounded(result.lap_time_s),
        "race_time_s": _rounded(result.race_time_s),
        "flight_time_s": _rounded(result.flight_time_s),
        "planned_duration_s": _rounded(result.planned_duration_s),
        "planned_lap_s": _rounded(result.planned_lap_s),
        "max_tracking_error_m": _rounded(result.max_tracking_error_m),
        "mean_tracking_error_m": _rounded(result.mean_tracking_error_m),
        "min_clearance_m": _rounded(result.min_clearance_m),
        "nearest_part": tr.nearest_part,
        "flown_clearance_m": _rounded(result.flown_clearance_m),
        "gate_offsets_m": [_rounded(x) for x in result.gate_offsets_m],
        "gate_times_s": [_rounded(x) for x in result.gate_times_s],
        "saturation_fraction": _rounded(result.saturation_fraction),
        "failure": result.failure,
        "failures": list(result.failures),
        "replans": [r.to_dict() for r in result.replans],
        "max_replan_latency_s": _rounded(result.max_replan_latency_s),
        "trajectory": {
            "method": tr.method,
            "scaling": tr.scaling,
            "v_max": tr.v_max,
            "a_max": tr.a_max,
            "gain": tr.gain,
            "max_spacing": tr.max_spacing,
            "length_m": _rounded(tr.length),
            "refinements": tr.refinements,
            "polyline_legs": list(tr.polyline_legs),
            "optimiser": dict(tr.info) if tr.info else None,  # status, iterations, solve time
        },
        "settings": _flight_settings(s),
    }


def _flight_settings(s: FlightSettings) -> dict:
    """The flight's settings in its record: PyBullet's drag and ground effect only where
    PyBullet flew (crazyflow flies its own model's drag and no ground effect, always)."""
    out = {
        "sim": s.sim,  # the simulator that flew
        "ctrl_freq": s.ctrl_freq,
        "pyb_freq": s.pyb_freq,
        "acc_preview": s.acc_preview,
        "acc_window": s.acc_window,
        "latency": s.latency,  # how replans were timed: "measured" or the seconds flown
    }
    if s.sim == "pybullet":
        out.update(drag=s.drag, ground_effect=s.ground_effect)
    return out
