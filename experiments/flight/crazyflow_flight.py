"""Fly in crazyflow, lsy_drone_racing's simulator, beside PyBullet; judged by the same rules.

The peer's conditions: their Crazyflie (`cf21B_500`), `first_principles` dynamics at 500 Hz
and full-state commands at 50 Hz (`FlightSettings.sim = "crazyflow"` makes those the default
rates), the drone starting at rest on the ground. Each control step sends what their state
interface takes: position, velocity, acceleration, yaw (as a quaternion) and body rates, all
from our `Schedule` (takeoff, hover, our trajectory, hold, land), as the PyBullet flight asks.

How the commands are made, each choice measured on the default track's and lsy level 2's
splines (`experiments/flight/README.md` has the figures):
- the acceleration is the trajectory's averaged over `acc_window` around `acc_preview` ahead
  (crazyflow's defaults 0.14 s and 0.14 s): with its gains and zero rate setpoints, the
  Mellinger attitude loop follows a new attitude with a ~0.14 s lag, its rotors with ~0.06 s,
  and its torque limit turns the lean over at most ~280 rad/s^2, while our time-scaled spline
  switches between +-a_max at once; a lead as long as the lag, spread over a ramp the drone
  can turn through, roughly halves the tracking error of PyBullet's 0.08 s point preview;
- the thrust cancels the model's own drag (`first_principles` has linear body-frame drag,
  ~2 m/s^2 at 4 m/s), as the PyBullet flight cancels its model's, and is scaled to the state
  controller's thrust feed-forward (`crazyflow_child.thrust_ratio`; raw, the drone hovers
  ~8 cm high); both done in the child, from crazyflow's own parameters;
- roll and pitch rates are sent as zero, as lsy's example state controllers send them: the
  rates of the commanded attitude (from the previewed acceleration) fed forward made the
  Mellinger rate loop lose control unless the acceleration was averaged over >= 0.2 s, and
  even then a 0.04 s shorter window lost control again (too fragile to fly 100 drawn drones).

A true track's drawn conditions are flown as in PyBullet (`fly._Disturbances`, the same draws
from the same generator): the start pose (yaw, roll and pitch included), the mass and inertia
offsets on crazyflow's own drone model (the controller keeps the nominal ones), normal noise
on the state command or on the rotors' thrusts, and the world-frame force and torque
disturbance, drawn per control step or per physics step.

crazyflow runs in a child process (`crazyflow_child.py`, with ``SCIPY_ARRAY_API=1``, which it
needs before SciPy is imported), never in the user's. A trial set without replanning is one
batched simulation of N worlds (`fly_batch`); with replanning the N worlds advance together a
control step at a time (`fly_replanning`), each replanning on its own as it sees its true
track. The flown states come back and are judged here by our geometry: gate passes and lap by
`detect.gate_passes` (`collision.gates`), contacts of the drone's collision cylinder (the
PyBullet URDF's: r 0.06 m, 0.025 m tall) with the true track's parts and the ground, arena,
landing, all through `fly._judge`, the one judge of both simulators.
"""

from __future__ import annotations

import io
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from collision.parts import track_parts
from collision.track import FlightConditions, Track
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
    "fly_replanning",
]

DRONE = "cf21B_500"  # lsy_drone_racing's levels: [sim] drone_model
DYNAMICS = "first_principles"  # [sim] physics
GRAVITY = 9.81
BODY_RADIUS = 0.06  # the drone's collision cylinder, as PyBullet's (experiments/flight/cf2x.urdf)
BODY_HALF_HEIGHT = 0.0125
GROUND = "ground"  # the name PyBullet's contacts give the ground (experiments.flight.sim)
INSTALL_HINT = CRAZYFLOW_HINT
CHILD = Path(__file__).with_name("crazyflow_child.py")
WINDOW_SAMPLES = 9  # points averaged over the acceleration window


@dataclass(frozen=True)
class WorldConditions:
    """One world's drone: where it rests (position, yaw, roll, pitch) and the true track's
    drawn `FlightConditions` (mass and inertia offsets, noise, disturbances) — what the
    PyBullet flight of the same true track flies."""

    start: tuple[float, float, float]
    yaw: float = 0.0
    drawn: FlightConditions | None = None

    @classmethod
    def of(cls, track: Track) -> WorldConditions:
        return cls(
            tuple(float(x) for x in track.start_pos), float(track.start_yaw), track.conditions
        )

    @property
    def quat(self) -> np.ndarray:
        """The resting attitude (x, y, z, w), PyBullet's getQuaternionFromEuler order."""
        from scipy.spatial.transform import Rotation

        c = self.drawn
        roll, pitch = (c.start_roll, c.start_pitch) if c is not None else (0.0, 0.0)
        return Rotation.from_euler("xyz", [roll, pitch, self.yaw]).as_quat()

    @property
    def disturbed(self) -> bool:
        c = self.drawn
        return c is not None and (
            c.action_noise > 0 or bool(np.any(c.force)) or bool(np.any(c.torque))
        )


available = crazyflow_available


def require() -> None:
    if not available():
        raise InputError(f"--sim crazyflow: crazyflow is not installed; {INSTALL_HINT}")


def fly_trajectory_crazyflow(
    traj: Trajectory,
    track: Track,
    settings: FlightSettings | None = None,
    *,
    replanner=None,
    **overrides,
):
    """Fly `traj` over `track` (the true track) in crazyflow: a `FlightResult`. `replanner`
    (`experiments.flight.sensing.Replanner`) observes and replans in flight, as in PyBullet."""
    if overrides or settings is None:
        base = settings.model_dump(exclude_unset=True) if settings is not None else {}
        settings = validate(FlightSettings, {"sim": "crazyflow", **base, **overrides}, "fly")
    if replanner is not None:
        return fly_replanning([traj], [track], settings, [replanner])[0]
    return fly_batch([traj], [track], settings)[0]


def _schedules(trajs, tracks, s: FlightSettings):
    from experiments.flight.schedule import Schedule

    if len(trajs) != len(tracks) or not trajs:
        raise ValueError("crazyflow: one trajectory per true track, at least one")
    require()
    conds = [WorldConditions.of(tr) for tr in tracks]
    scheds = [
        Schedule.from_settings(np.asarray(c.start, dtype=float), traj, s)
        for traj, c in zip(trajs, conds, strict=True)
    ]
    return conds, scheds


def _setup(conds: list[WorldConditions], s: FlightSettings, mode: str, calibrate: bool) -> dict:
    def drawn(c, name, default):
        return getattr(c.drawn, name) if c.drawn is not None else default

    return {
        "mode": mode,
        "start": np.array([c.start for c in conds], dtype=float),
        "quat0": np.array([c.quat for c in conds], dtype=float),
        "mass_offset": np.array([drawn(c, "mass_offset", 0.0) for c in conds], dtype=float),
        "inertia_offset": np.array(
            [drawn(c, "inertia_offset", (0.0, 0.0, 0.0)) for c in conds], dtype=float
        ),
        "freq": s.pyb_freq,
        "ctrl_freq": s.ctrl_freq,
        "drone": DRONE,
        "dynamics": DYNAMICS,
        "calibrate": calibrate,
        "disturbed": any(c.disturbed for c in conds),
    }


def fly_batch(
    trajs: list[Trajectory],
    tracks: list[Track],
    settings: FlightSettings,
    *,
    calibrate: bool = True,
) -> list:
    """Fly world i's `trajs[i]` over its true track `tracks[i]` (its start pose and drawn
    drone too), all N worlds in one batched crazyflow simulation; one `FlightResult` per
    world, in order. `calibrate` (default): the commanded acceleration cancels the model's
    drag and is scaled to the state controller's thrust feed-forward; False sends the
    trajectory's own."""
    s = settings
    conds, scheds = _schedules(trajs, tracks, s)
    sub = s.pyb_freq // s.ctrl_freq
    n_ctrl = [int(math.ceil(sc.duration * s.ctrl_freq)) for sc in scheds]
    steps = max(n_ctrl)
    made: dict[tuple, tuple] = {}  # worlds flying the same schedule share its commands
    refs = []
    for traj, sc in zip(trajs, scheds, strict=True):
        key = (id(traj), tuple(sc.start))
        if key not in made:
            made[key] = commands(sc, np.arange(steps), s)
        refs.append(made[key])
    cmds = np.stack([r[0] for r in refs])
    ff_vel = np.stack([r[3] for r in refs])
    req = {"cmds": cmds, "ff_vel": ff_vel}
    if any(c.disturbed for c in conds):
        noise = [Noise(c.drawn, sub) for c in conds]
        parts = [
            [nz.step(cmds[i, k], refs[i][1][k]) for k in range(steps)] for i, nz in enumerate(noise)
        ]
        req["cmds"] = np.array([[p[0] for p in w] for w in parts])
        for j, name in enumerate(("force", "torque", "thrust_noise"), start=1):
            req[name] = np.array([[p[j] for p in w] for w in parts])
    with Child(_setup(conds, s, "batch", calibrate)) as child:
        out = child.batch(req)
    return [
        judge_world(out, i, scheds[i], refs[i][1:3], n_ctrl[i], trajs[i], tracks[i], s)
        for i in range(len(trajs))
    ]


def fly_replanning(
    trajs: list[Trajectory],
    tracks: list[Track],
    settings: FlightSettings,
    replanners: list,
    *,
    calibrate: bool = True,
) -> list:
    """Fly N worlds together a control step at a time, each with its own `Replanner`
    (`experiments.flight.sensing`): at every step each world observes from the state it was
    read in, replans when it sees a moved object and flies its new trajectory once the replan
    takes over, as the PyBullet loop (`fly._fly`) does for one (the new trajectory equals the
    old one until it takes over; the step of the replan already previews its acceleration). A
    world whose replan finds nothing ends there (its failure, as in PyBullet); one that lost
    control stops being commanded. One `FlightResult` per world, in order."""
    from experiments.flight.fly import ABORT_OUTSIDE, ABORT_TILT

    s = settings
    conds, scheds = _schedules(trajs, tracks, s)
    n = len(scheds)
    sub, dt = s.pyb_freq // s.ctrl_freq, 1.0 / s.ctrl_freq
    n_ctrl = [int(math.ceil(sc.duration * s.ctrl_freq)) for sc in scheds]
    events: list[list] = [[] for _ in range(n)]
    phases: list[list[str]] = [[] for _ in range(n)]
    ref_pv: list[list] = [[] for _ in range(n)]
    active = [True] * n
    pos = np.array([c.start for c in conds], dtype=float)
    last = [None] * n
    noise = [Noise(c.drawn, sub) for c in conds]
    disturbed = any(c.disturbed for c in conds)
    rec: list[list[np.ndarray]] = []
    with Child(_setup(conds, s, "stream", calibrate)) as child:
        k = 0
        while any(active):
            t = k * dt
            cmd, ff, force, torque, tnoise = [], [], [], [], []
            for i, sc in enumerate(scheds):
                if active[i] and k >= n_ctrl[i]:
                    active[i] = False  # flown to the end of its schedule
                if active[i] and replanners[i] is not None:
                    ph = sc.phase_at(t).name
                    new, why = replanners[i].step(t, ph, pos[i], sc.phase("track").start, sc.traj)
                    if why:
                        events[i].append((t, why))
                        active[i], n_ctrl[i] = False, k
                    elif new is not None:
                        sc.set_trajectory(new)
                        n_ctrl[i] = int(math.ceil(sc.duration * s.ctrl_freq))
                if active[i]:
                    got = commands(sc, [k], s)
                    c16, ph, pv, fv = got[0][0], got[1][0], got[2][0], got[3][0]
                    phases[i].append(ph)
                    ref_pv[i].append(pv)
                    last[i] = (c16, fv)
                elif last[i] is None:  # ended before its first command: held at rest
                    got = commands(sc, [k], s)
                    last[i], ph = (got[0][0], got[3][0]), "off"
                else:
                    ph = "off"
                c16, fv = last[i]
                parts = noise[i].step(c16, ph) if disturbed and active[i] else None
                cmd.append(parts[0] if parts else c16)
                ff.append(fv)
                if disturbed:
                    parts = parts or (c16, np.zeros((sub, 3)), np.zeros((sub, 3)), np.zeros(4))
                    force.append(parts[1])
                    torque.append(parts[2])
                    tnoise.append(parts[3])
            req = {"cmds": np.array(cmd), "ff_vel": np.array(ff)}
            if disturbed:
                req.update(
                    force=np.array(force), torque=np.array(torque), thrust_noise=np.array(tnoise)
                )
            got = child.step(req)
            rec.append([got[name] for name in STATE_NAMES])
            pos = got["pos"][:, -1]
            for i in range(n):  # lost control: the flight stops after this step, as in PyBullet
                if active[i]:
                    tilt = math.acos(max(-1.0, min(1.0, rotations(got["quat"][i, -1:])[0, 2, 2])))
                    if tilt > ABORT_TILT or not tracks[i].arena.contains(pos[i], ABORT_OUTSIDE):
                        active[i], n_ctrl[i] = False, k + 1
            k += 1
    out = {name: np.concatenate([r[j] for r in rec], axis=1) for j, name in enumerate(STATE_NAMES)}
    return [
        judge_world(
            out,
            i,
            scheds[i],
            (phases[i], np.array(ref_pv[i]).reshape(-1, 6)),
            n_ctrl[i],
            scheds[i].traj,
            tracks[i],
            s,
            replans=tuple(replanners[i].records) if replanners[i] is not None else (),
            events=tuple(events[i]),
        )
        for i in range(n)
    ]


STATE_NAMES = ("pos", "quat", "vel", "ang_vel", "saturated")


def references(sched, t: np.ndarray):
    """`Schedule.reference` at many times at once: (phase names, pos, vel, acc), the same
    values (takeoff and land on their min-jerk profiles, the track phase on the trajectory)."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    phases = sched.phases
    ends = np.array([ph.end for ph in phases])
    idx = np.minimum(np.searchsorted(ends, t, side="right"), len(phases) - 1)
    pos, vel, acc = (np.zeros((len(t), 3)) for _ in range(3))
    land = sched.phase("land")

    def min_jerk(a, b, duration, local):
        tau = np.clip(local / duration, 0.0, 1.0)[:, None]
        d = np.asarray(b, dtype=float) - np.asarray(a, dtype=float)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
        dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
        return a + s * d, ds * d, dds * d

    for j, ph in enumerate(phases):
        m = idx == j
        if not m.any():
            continue
        local = t[m] - ph.start
        if ph.name == "takeoff":
            got = min_jerk(sched.start, sched.top, ph.duration, local)
        elif ph.name == "track":
            got = sched.traj.states(local)
        elif ph.name in ("hover", "hold"):
            at = sched.top if ph.name == "hover" else sched.end
            got = (np.repeat(np.asarray(at, dtype=float)[None], m.sum(), 0), 0.0, 0.0)
        else:  # land, and off (the land profile's end)
            got = min_jerk(sched.end, sched.ground, land.duration, t[m] - land.start)
        pos[m], vel[m], acc[m] = got
    return [phases[j].name for j in idx], pos, vel, acc


def commands(sched, ks, s: FlightSettings):
    """crazyflow's 16-value state commands at control steps `ks`: our schedule's position,
    velocity and yaw, the acceleration `acc_preview` ahead (averaged over `acc_window`), zero
    roll and pitch rates and the yaw rate (why: the module's docstring); with the phases, the
    reference (pos, vel) for the states table and the velocity whose drag the thrust cancels
    (the previewed one: when that acceleration is flown)."""
    t = np.atleast_1d(np.asarray(ks, dtype=float)) / s.ctrl_freq
    phases, pos, vel, acc = references(sched, t)
    ahead = t + s.acc_preview
    _, _, ff_vel, _ = references(sched, ahead)
    if s.acc_window > 0:  # the acceleration averaged over the window around the preview
        us = np.linspace(-s.acc_window / 2, s.acc_window / 2, WINDOW_SAMPLES)
        acc = references(sched, (ahead[:, None] + us[None]).ravel())[3]
        acc = acc.reshape(len(t), WINDOW_SAMPLES, 3).mean(axis=1)
    elif s.acc_preview > 0:
        acc = references(sched, ahead)[3]
    yaw = np.full(len(t), float(sched.traj.yaw))  # a trajectory keeps one yaw (yaw rate 0)
    zero = np.zeros(len(t))
    quat = np.stack([zero, zero, np.sin(yaw / 2), np.cos(yaw / 2)], axis=1)
    cmd = np.concatenate([pos, vel, acc, quat, np.zeros((len(t), 3))], axis=1)
    return cmd, phases, np.concatenate([pos, vel], axis=1), ff_vel


class Noise:
    """A world's per-control-step draws of its drawn conditions, in the PyBullet flight's own
    order from the same generator (`fly._Disturbances`: force, torque, ten normals, then at
    lsy's rate a force and torque for every physics step; a test holds the two equal), turned
    into what crazyflow takes: the noisy state command, the world-frame force and torque of
    each physics step, the rotors' thrust noise. Drawn three calls a step, not 2 + 2 per
    physics step: the same numbers, for 100 worlds in a fraction of a second."""

    def __init__(self, drawn: FlightConditions | None, sub: int) -> None:
        c = drawn or FlightConditions()
        self.cond, self.sub = c, sub
        self.active = c.action_noise > 0 or bool(np.any(c.force)) or bool(np.any(c.torque))
        self.rng = np.random.default_rng(c.noise_seed)
        self.lo = np.concatenate([np.asarray(c.force[0], float), np.asarray(c.torque[0], float)])
        self.hi = np.concatenate([np.asarray(c.force[1], float), np.asarray(c.torque[1], float)])

    def step(self, cmd: np.ndarray, phase: str):
        zero = np.zeros((self.sub, 3))
        if not self.active:
            return cmd, zero, zero, np.zeros(4)
        c, rng = self.cond, self.rng
        ft = rng.uniform(self.lo, self.hi)  # force, then torque
        n = rng.normal(0.0, 1.0, 10) * c.action_noise
        if phase == "off":  # on the ground, motors off, nothing pushes
            return cmd, zero, zero, np.zeros(4)
        out, tnoise = cmd.copy(), np.zeros(4)
        if c.action_noise_on == "thrust":
            tnoise = n[:4]
        else:  # on the setpoint: position, velocity, acceleration, yaw
            out[0:9] += n[:9]
            y = 2 * math.atan2(cmd[11], cmd[12]) + n[9]
            out[9:13] = [0.0, 0.0, math.sin(y / 2), math.cos(y / 2)]
        if c.disturb_every == "physics":  # lsy: a fresh push at every physics step
            ft = rng.uniform(self.lo, self.hi, size=(self.sub, 6))
        else:
            ft = np.repeat(ft[None], self.sub, axis=0)
        return out, ft[:, :3], ft[:, 3:], tnoise


def jax_cache_dir() -> str:
    """JAX's persistent compilation cache: GATEPLAN_JAX_CACHE, or ~/.cache/gateplan/jax
    ("" turns it off)."""
    given = os.environ.get("GATEPLAN_JAX_CACHE")
    if given is not None:
        return given
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "gateplan", "jax")


class Child:
    """The crazyflow child process: `batch` (all control steps at once) or `step` (one control
    step of every world, for flights that replan). A context manager: the process ends with it,
    and a failure in it is a one-line `FlightError`."""

    def __init__(self, setup: dict) -> None:
        env = {**os.environ, "SCIPY_ARRAY_API": "1", "GATEPLAN_JAX_CACHE": jax_cache_dir()}
        env.pop("PYTHONPATH", None)  # the child imports crazyflow only, nothing of ours
        # in a folder of its own: MuJoCo writes MUJOCO_LOG.TXT (its warnings) where it runs
        self.scratch = tempfile.TemporaryDirectory(prefix="gateplan-crazyflow-")
        self.err = open(os.path.join(self.scratch.name, "stderr.txt"), "w+b")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [sys.executable, str(CHILD)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.err,
            env=env,
            cwd=self.scratch.name,
        )
        self.info: dict = {}
        self._send(setup)

    def __enter__(self) -> Child:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _send(self, arrays: dict) -> None:
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        data = buf.getvalue()
        try:
            self.proc.stdin.write(struct.pack("<Q", len(data)) + data)
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError):
            self._failed()

    def _receive(self) -> dict:
        head = self.proc.stdout.read(8)
        if len(head) < 8:
            self._failed()
        (size,) = struct.unpack("<Q", head)
        with np.load(io.BytesIO(self.proc.stdout.read(size))) as z:
            out = {k: z[k] for k in z.files}
        if "info" in out:
            self.info = json.loads(str(out.pop("info")))
        return out

    def _failed(self):
        code = self.proc.wait()
        self.err.seek(0)
        lines = self.err.read().decode(errors="replace").strip().splitlines() or ["(no output)"]
        raise FlightError(f"crazyflow flight failed (exit {code}): {lines[-1]}")

    def batch(self, req: dict) -> dict:
        self._send(req)
        out = self._receive()
        out["info"] = self.info
        return out

    def step(self, req: dict) -> dict:
        self._send(req)
        return self._receive()

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._send({"stop": np.array(True)})
                self._receive()
            except FlightError:
                pass
            self.proc.stdin.close()
            self.proc.wait()
        self.proc.stdout.close()
        self.err.close()
        self.scratch.cleanup()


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


def judge_world(out, i, sched, ref, n_ctrl, traj, track, s, replans=(), events=()):
    """World i's flown states, cut as the PyBullet loop would cut them (lost control), judged
    by `fly._judge`; `ref` is (phases, reference pos and vel) of each control step flown,
    `replans` and `events` what its replanner did and the failing events it met in flight."""
    from experiments.flight.fly import ABORT_OUTSIDE, ABORT_TILT, FlightLog, _judge

    phases, ref_pv = ref
    sub = s.pyb_freq // s.ctrl_freq
    dt_ctrl, dt_phys = 1.0 / s.ctrl_freq, 1.0 / s.pyb_freq
    pos = out["pos"][i, : n_ctrl * sub]
    vel = out["vel"][i, : n_ctrl * sub]
    rot = rotations(out["quat"][i, : n_ctrl * sub])
    sat = out["saturated"][i, : n_ctrl * sub]
    times = (np.arange(len(pos)) + 1) * dt_phys
    failure, events = "", list(events)
    ends = np.arange(1, n_ctrl + 1) * sub - 1  # the state at the end of each control step
    tilt = np.arccos(np.clip(rot[ends, 2, 2], -1.0, 1.0))
    far = ~track.arena.contains(pos[ends], ABORT_OUTSIDE)
    lost = np.flatnonzero((tilt > ABORT_TILT) | far)
    if len(lost):  # the flight stops after this control step, as in PyBullet
        k = int(lost[0])
        failure = "lost control"
        events.append(
            (k * dt_ctrl, f"lost control at t={k * dt_ctrl:.2f} s (flipped or far outside)")
        )
        n_ctrl = k + 1
        pos, vel, rot, sat, times = (a[: n_ctrl * sub] for a in (pos, vel, rot, sat, times))
        ends = ends[:n_ctrl]
    # crazyflow has no ground body: a drone at rest sits at its floor, z = -0.001 m (PyBullet's
    # slab holds it above 0). On the floor is on the ground, not out of the arena.
    floor = np.column_stack([pos[:, :2], np.maximum(pos[:, 2], 0.0)])
    inside = track.arena.contains(floor)
    left = not inside.all()
    if left:
        tp = float(times[np.argmin(inside)])
        events.append((tp, f"left the arena at t={tp:.2f} s"))
    t_airborne, t_landing = sched.phase("takeoff").end, sched.phase("land").start
    contacts = contact_log(touching(pos, rot, track, t_airborne, t_landing, times), times)
    # the states table: at each control step, the state it was read from (the rest pose first)
    c = WorldConditions.of(track)
    rest = rotations(np.asarray(c.quat, dtype=float)[None])
    pos_k = np.vstack([np.asarray(sched.start, dtype=float), pos[ends[: n_ctrl - 1]]])
    vel_k = np.vstack([np.zeros(3), vel[ends[: n_ctrl - 1]]])
    rpy_k = np.vstack([_euler(rest), _euler(rot[ends[: n_ctrl - 1]])])
    ref_pv = np.asarray(ref_pv)
    err = np.linalg.norm(pos_k - ref_pv[:n_ctrl, :3], axis=1)
    rows = [
        (k * dt_ctrl, phases[k], *pos_k[k], *vel_k[k], *rpy_k[k], *ref_pv[k], float(err[k]))
        for k in range(n_ctrl)
    ]
    in_track = np.repeat(np.array([ph == "track" for ph in phases[:n_ctrl]]), sub)
    saturated = int(np.sum(sat & in_track))
    log = FlightLog(
        rows, pos, times, contacts, left, failure, saturated, sub, tuple(replans), tuple(events)
    )
    return _judge(log, sched, traj, track, s)
