"""Fly in crazyflow, lsy_drone_racing's simulator, beside PyBullet; judged by the same rules.

The peer's conditions: their Crazyflie (`cf21B_500`), `first_principles` dynamics at 500 Hz
and full-state commands at 50 Hz (`FlightSettings.sim = "crazyflow"` makes those the default
rates), the drone starting at rest on the ground. Each control step sends what their state
interface takes: position, velocity, acceleration, yaw (as a quaternion) and body rates, all
from our `Schedule` (takeoff, hover, our trajectory, hold, land), as the PyBullet flight asks
(acceleration taken `acc_preview` ahead). Two choices, both measured on the default track's
spline: the acceleration is scaled to the state controller's thrust feed-forward
(`crazyflow_child.thrust_ratio`; raw, the drone hovers ~8 cm high and overshoots into gate 1),
and the roll and pitch rates are sent as zero, as lsy's example state controllers send them
(the flat rates of `body_rates`, from the spline's finite-difference jerk, made the Mellinger
rate term lose control at 2 m/s); the yaw rate is the trajectory's.

crazyflow runs in a child process (`crazyflow_child.py`, with ``SCIPY_ARRAY_API=1``, which it
needs before SciPy is imported), never in the user's. A trial set is one batched simulation of
N worlds (`fly_batch`). The flown states come back and are judged here by our geometry: gate
passes and lap by `detect.gate_passes` (`collision.gates`), contacts of the drone's collision
cylinder (the PyBullet URDF's: r 0.06 m, 0.025 m tall) with the true track's parts and the
ground, arena, landing, all through `fly._judge`, the one judge of both simulators.

Not reproduced (yet): the per-trial drone randomisations and disturbances of lsy's levels
(start, mass, inertia, action and dynamics noise) — `WorldConditions` is the seam for them.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from collision.parts import track_parts
from collision.track import Track
from experiments.flight.detect import ContactLog
from experiments.flight.settings import CRAZYFLOW_HINT, FlightSettings, crazyflow_available
from experiments.settings import validate
from planners.errors import FlightError, InputError
from planners.motion.clearance import part_distances
from planners.motion.curve import Trajectory

__all__ = [
    "DRONE",
    "DYNAMICS",
    "WorldConditions",
    "available",
    "require",
    "fly_trajectory_crazyflow",
    "fly_batch",
]

DRONE = "cf21B_500"  # lsy_drone_racing's levels: [sim] drone_model
DYNAMICS = "first_principles"  # [sim] physics
GRAVITY = 9.81
BODY_RADIUS = 0.06  # the drone's collision cylinder, as PyBullet's (experiments/flight/cf2x.urdf)
BODY_HALF_HEIGHT = 0.0125
GROUND = "ground"  # the name PyBullet's contacts give the ground (experiments.flight.sim)
INSTALL_HINT = CRAZYFLOW_HINT
CHILD = Path(__file__).with_name("crazyflow_child.py")


@dataclass(frozen=True)
class WorldConditions:
    """Per-world drone conditions of a trial: the seam for the uncertainty issue's
    randomisations (mass, inertia, action noise, disturbances) once they exist; today every
    world flies the nominal drone from the track's start."""

    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


available = crazyflow_available


def require() -> None:
    if not available():
        raise InputError(f"--sim crazyflow: crazyflow is not installed; {INSTALL_HINT}")


def fly_trajectory_crazyflow(
    traj: Trajectory, track: Track, settings: FlightSettings | None = None, **overrides
):
    """Fly `traj` over `track` (the true track) in crazyflow: a `FlightResult`."""
    if overrides or settings is None:
        base = settings.model_dump(exclude_unset=True) if settings is not None else {}
        settings = validate(FlightSettings, {"sim": "crazyflow", **base, **overrides}, "fly")
    return fly_batch([traj], [track], settings)[0]


def fly_batch(
    trajs: list[Trajectory],
    tracks: list[Track],
    settings: FlightSettings,
    conditions: list[WorldConditions] | None = None,
    *,
    calibrate: bool = True,
) -> list:
    """Fly world i's `trajs[i]` over its true track `tracks[i]`, all N worlds in one batched
    crazyflow simulation; one `FlightResult` per world, in order. `calibrate` (default):
    scale the commanded acceleration to the state controller's thrust feed-forward
    (`crazyflow_child.thrust_ratio`); False sends the trajectory's own."""
    from experiments.flight.schedule import Schedule

    if len(trajs) != len(tracks) or not trajs:
        raise ValueError("fly_batch: one trajectory per true track, at least one")
    require()
    s = settings
    conditions = conditions or [WorldConditions()] * len(trajs)
    sub = s.pyb_freq // s.ctrl_freq
    scheds = [
        Schedule.from_settings(
            np.asarray(tr.start_pos, dtype=float) + np.asarray(c.start_offset), traj, s
        )
        for traj, tr, c in zip(trajs, tracks, conditions, strict=True)
    ]
    n_ctrl = [int(math.ceil(sc.duration * s.ctrl_freq)) for sc in scheds]
    steps = max(n_ctrl)
    made: dict[tuple, tuple] = {}  # worlds flying the same schedule share its commands
    refs = []
    for traj, sc in zip(trajs, scheds, strict=True):
        key = (id(traj), tuple(sc.start))
        if key not in made:
            made[key] = commands(sc, steps, s.ctrl_freq, s.acc_preview)
        refs.append(made[key])
    cmds = np.stack([r[0] for r in refs])
    starts = np.stack([sc.start for sc in scheds])
    out = run_child(cmds, starts, s.pyb_freq, s.ctrl_freq, calibrate)
    return [
        judge_world(out, i, scheds[i], refs[i], n_ctrl[i], sub, trajs[i], tracks[i], s)
        for i in range(len(trajs))
    ]


def commands(
    sched, steps: int, ctrl_freq: int, preview: float = 0.0
) -> tuple[np.ndarray, list[str], np.ndarray]:
    """crazyflow's 16-value state commands at each control step (the last one held past the
    schedule's end), the phases, and the reference (pos, vel) for the states table."""
    dt = 1.0 / ctrl_freq
    phases, pos, vel, acc, yaw = [], [], [], [], []
    for k in range(steps):
        ph, (p, v, a, y) = sched.reference(k * dt)
        if preview > 0:  # as the PyBullet flight: the attitude loop needs time to tilt
            a = sched.reference(k * dt + preview)[1][2]
        phases.append(ph)
        pos.append(p)
        vel.append(v)
        acc.append(a)
        yaw.append(y)
    pos, vel, acc = np.array(pos), np.array(vel), np.array(acc)
    yaw = np.unwrap(np.array(yaw, dtype=float))
    jerk = np.gradient(acc, dt, axis=0) if steps > 1 else np.zeros_like(acc)
    yaw_rate = np.gradient(yaw, dt) if steps > 1 else np.zeros_like(yaw)
    quat = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw / 2), np.cos(yaw / 2)], 1)
    rates = body_rates(acc, jerk, yaw, yaw_rate)
    rates[:, :2] = 0.0  # roll and pitch rates: none (why: the module's docstring)
    cmd = np.concatenate([pos, vel, acc, quat, rates], axis=1)
    return cmd, phases, np.concatenate([pos, vel], axis=1)


def body_rates(acc, jerk, yaw, yaw_rate) -> np.ndarray:
    """Body rates of a flat trajectory (Mellinger & Kumar 2011): thrust axis z_b along
    acc + g, heading from yaw; (p, q) from the jerk normal to z_b, r from the yaw rate."""
    thrust = acc + np.array([0.0, 0.0, GRAVITY])
    c = np.linalg.norm(thrust, axis=1, keepdims=True)
    zb = thrust / np.maximum(c, 1e-6)
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    yb = np.cross(zb, xc)
    yb /= np.maximum(np.linalg.norm(yb, axis=1, keepdims=True), 1e-6)
    xb = np.cross(yb, zb)
    h = (jerk - np.sum(zb * jerk, axis=1, keepdims=True) * zb) / np.maximum(c, 1e-6)
    p = -np.sum(h * yb, axis=1)
    q = np.sum(h * xb, axis=1)
    r = yaw_rate * zb[:, 2]
    return np.stack([p, q, r], axis=1)


def jax_cache_dir() -> str:
    """JAX's persistent compilation cache: GATEPLAN_JAX_CACHE, or ~/.cache/gateplan/jax
    ("" turns it off)."""
    given = os.environ.get("GATEPLAN_JAX_CACHE")
    if given is not None:
        return given
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "gateplan", "jax")


def run_child(
    cmds: np.ndarray, start: np.ndarray, freq: int, ctrl_freq: int, calibrate: bool = True
) -> dict:
    """Fly the commands in a crazyflow child process; its arrays (and `info`, a dict)."""
    buf = io.BytesIO()
    np.savez(
        buf,
        cmds=cmds,
        start=start,
        freq=freq,
        ctrl_freq=ctrl_freq,
        drone=DRONE,
        dynamics=DYNAMICS,
        calibrate=calibrate,
    )
    env = {**os.environ, "SCIPY_ARRAY_API": "1", "GATEPLAN_JAX_CACHE": jax_cache_dir()}
    env.pop("PYTHONPATH", None)  # the child imports crazyflow only, nothing of ours
    # in a folder of its own: MuJoCo writes MUJOCO_LOG.TXT (its warnings) where it runs
    with tempfile.TemporaryDirectory(prefix="gateplan-crazyflow-") as scratch:
        proc = subprocess.run(
            [sys.executable, str(CHILD)],
            input=buf.getvalue(),
            capture_output=True,
            env=env,
            cwd=scratch,
        )
    if proc.returncode != 0:
        lines = proc.stderr.decode(errors="replace").strip().splitlines() or ["(no output)"]
        raise FlightError(f"crazyflow flight failed (exit {proc.returncode}): {lines[-1]}")
    with np.load(io.BytesIO(proc.stdout)) as z:
        out = {k: z[k] for k in z.files}
    out["info"] = json.loads(str(out["info"]))
    return out


def rotations(quat: np.ndarray) -> np.ndarray:
    """(S, 3, 3) body -> world rotations of (S, 4) x, y, z, w quaternions."""
    x, y, z, w = (quat[:, i] for i in range(4))
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], 1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], 1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], 1),
        ],
        axis=1,
    )


def _body_points(pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """(S, 17, 3): the collision cylinder's centre and its two rims, 8 points each."""
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.stack([BODY_RADIUS * np.cos(a), BODY_RADIUS * np.sin(a)], 1)
    local = np.concatenate(
        [
            np.zeros((1, 3)),
            np.column_stack([ring, np.full(8, BODY_HALF_HEIGHT)]),
            np.column_stack([ring, np.full(8, -BODY_HALF_HEIGHT)]),
        ]
    )
    return pos[:, None, :] + np.einsum("sij,pj->spi", rot, local)


def touching(pos, rot, track: Track, ground_from: float, ground_to: float, times) -> dict:
    """The physics steps at which the drone's collision cylinder touches something, with the
    names: the true track's parts (uninflated, `collision.parts`), and the ground between
    `ground_from` and `ground_to`, once the drone has lifted off (outside it the drone rests
    on the ground by design, as in PyBullet). Steps touching nothing are absent."""
    parts = track_parts(track, inflated=False)
    names: dict[int, set[str]] = {}
    reach = math.hypot(BODY_RADIUS, BODY_HALF_HEIGHT) + 1e-6
    if parts and len(pos):
        near = np.flatnonzero(part_distances(pos, parts).min(axis=1) <= reach)
        if len(near):
            pts = _body_points(pos[near], rot[near])
            d = part_distances(pts.reshape(-1, 3), parts).reshape(len(near), pts.shape[1], -1)
            hit = (d <= 0.0).any(axis=1)
            for row, i in zip(hit, near, strict=True):
                if row.any():
                    names[int(i)] = {parts[j].name for j in np.flatnonzero(row)}
    airborne = (times >= ground_from) & (times < ground_to)
    up = np.flatnonzero(pos[:, 2] > reach)  # a ground start rests on the ground until it lifts
    airborne &= np.arange(len(pos)) >= (up[0] if len(up) else len(pos))
    low = np.flatnonzero(airborne & (pos[:, 2] <= reach))
    if len(low):
        z = _body_points(pos[low], rot[low])[:, :, 2].min(axis=1)
        for i in low[z <= 0.0]:
            names.setdefault(int(i), set()).add(GROUND)
    return names


def contact_log(names: dict[int, set[str]], times: np.ndarray) -> ContactLog:
    """The contacts as events (`detect.ContactLog`): a body counts when the drone starts
    touching it, step by step as PyBullet's contacts are logged."""
    log = ContactLog.empty()
    for i in sorted(names):
        if i - 1 not in names and log.touching:  # a step touching nothing came between
            log.update(times[i - 1], set())
        log.update(times[i], names[i])
    return log


def _euler(rot: np.ndarray) -> np.ndarray:
    """(S, 3) roll, pitch, yaw (ZYX) of (S, 3, 3) rotations (as `fly._euler`)."""
    pitch = -np.arcsin(np.clip(rot[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(rot[:, 2, 1], rot[:, 2, 2])
    yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])
    return np.stack([roll, pitch, yaw], 1)


def judge_world(out, i, sched, ref, n_ctrl, sub, traj, track, s):
    """World i's flown states, cut as the PyBullet loop would cut them (lost control), judged
    by `fly._judge`."""
    from experiments.flight.fly import ABORT_OUTSIDE, ABORT_TILT, FlightLog, _judge

    _, phases, ref_pv = ref
    dt_ctrl, dt_phys = 1.0 / s.ctrl_freq, 1.0 / s.pyb_freq
    pos = out["pos"][i, : n_ctrl * sub]
    vel = out["vel"][i, : n_ctrl * sub]
    rot = rotations(out["quat"][i, : n_ctrl * sub])
    sat = out["saturated"][i, : n_ctrl * sub]
    times = (np.arange(len(pos)) + 1) * dt_phys
    failure = ""
    ends = np.arange(1, n_ctrl + 1) * sub - 1  # the state at the end of each control step
    tilt = np.arccos(np.clip(rot[ends, 2, 2], -1.0, 1.0))
    far = ~track.arena.contains(pos[ends], ABORT_OUTSIDE)
    lost = np.flatnonzero((tilt > ABORT_TILT) | far)
    if len(lost):  # the flight stops after this control step, as in PyBullet
        k = int(lost[0])
        failure = f"lost control at t={k * dt_ctrl:.2f} s (flipped or far outside)"
        n_ctrl = k + 1
        pos, vel, rot, sat, times = (a[: n_ctrl * sub] for a in (pos, vel, rot, sat, times))
    # crazyflow has no ground body: a drone at rest sits at its floor, z = -0.001 m (PyBullet's
    # slab holds it above 0). On the floor is on the ground, not out of the arena.
    floor = np.column_stack([pos[:, :2], np.maximum(pos[:, 2], 0.0)])
    inside = track.arena.contains(floor)
    left = not inside.all()
    if left:
        failure = f"left the arena at t={times[np.argmin(inside)]:.2f} s"
    t_airborne, t_landing = sched.phase("takeoff").end, sched.phase("land").start
    contacts = contact_log(touching(pos, rot, track, t_airborne, t_landing, times), times)
    # the states table: at each control step, the state it was read from
    start = np.asarray(sched.start, dtype=float)
    pos_k = np.vstack([start, pos[ends[: n_ctrl - 1]]])
    vel_k = np.vstack([np.zeros(3), vel[ends[: n_ctrl - 1]]])
    rpy_k = np.vstack([np.zeros(3), _euler(rot[ends[: n_ctrl - 1]])])
    err = np.linalg.norm(pos_k - ref_pv[:n_ctrl, :3], axis=1)
    rows = [
        (k * dt_ctrl, phases[k], *pos_k[k], *vel_k[k], *rpy_k[k], *ref_pv[k], float(err[k]))
        for k in range(n_ctrl)
    ]
    in_track = np.repeat(np.array([ph == "track" for ph in phases[:n_ctrl]]), sub)
    saturated = int(np.sum(sat & in_track))
    log = FlightLog(rows, pos, times, contacts, left, failure, saturated, sub)
    return _judge(log, sched, traj, track, s)
