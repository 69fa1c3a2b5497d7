"""The crazyflow side of a flight, in its own process: N worlds, state commands in, states out.

Run as a script (``python .../crazyflow_child.py``) by `experiments.flight.crazyflow_flight`,
with ``SCIPY_ARRAY_API=1`` in its environment (crazyflow needs it before SciPy is imported, so
it never runs in the user's own process). It imports numpy, JAX and crazyflow only, nothing of
gateplan. Every message is a length-prefixed ``.npz`` (8 bytes, little endian, then the file).

The first message sets the worlds up: ``mode`` ("batch" or "stream"), ``start`` (N, 3) and
``quat0`` (N, 4, x y z w) the resting poses, ``mass_offset`` (N,) and ``inertia_offset`` (N, 3)
on the drone model's own mass and inertia diagonal (the controller keeps the nominal ones, as
on lsy's randomised drones), ``freq`` and ``ctrl_freq`` (Hz), ``drone`` and ``dynamics``
(crazyflow names), ``calibrate``, ``disturbed``. Then per control step (all T at once in
"batch", one message each in "stream", ended by a message with ``stop``): ``cmds`` (N, [T,] 16)
crazyflow's full-state command ([pos, vel, acc, quat xyzw, body rates]), ``ff_vel`` (N, [T,] 3)
the velocity whose drag the thrust must cancel and, when ``disturbed``, ``force`` and
``torque`` (N, [T,] sub, 3: world frame, N and N m, per physics step) and ``thrust_noise``
(N, [T,] 4: N per rotor while the motors run). Answer: per physics step ``pos``, ``quat``,
``vel``, ``ang_vel`` (N, T * sub, 3|4) and ``saturated`` (a rotor at its speed limit), and
``info`` (batch: once; stream: one answer per control step, ``info`` with the last).

A control step stages the command and runs ``freq / ctrl_freq`` physics steps of crazyflow's
own pipeline (its Mellinger state controller runs on the first), compiled once: a batch is one
``lax.scan`` over the T control steps, a stream one compiled call per control step.
"""

from __future__ import annotations

import io
import json
import os
import struct
import sys
import time


def main() -> int:
    if os.environ.get("SCIPY_ARRAY_API") != "1":
        print("crazyflow_child: SCIPY_ARRAY_API=1 must be set", file=sys.stderr)
        return 2
    answer = os.fdopen(os.dup(1), "wb")  # the answer's channel; what the libraries print
    os.dup2(2, 1)  # ("Failed to import warp", ...) goes to stderr instead
    source = sys.stdin.buffer
    setup = read_message(source)
    t0 = time.perf_counter()
    worlds = Worlds(setup)
    if str(setup["mode"]) == "batch":
        out = worlds.batch(read_message(source))
        out["info"] = worlds.info(t0)
        write_message(answer, out)
    else:
        while True:
            req = read_message(source)
            if "stop" in req:
                write_message(answer, {"info": worlds.info(t0)})
                break
            write_message(answer, worlds.step(req))
    answer.close()
    return 0


def read_message(source) -> dict:
    import numpy as np

    head = source.read(8)
    if len(head) < 8:
        raise EOFError("crazyflow_child: the request ended early")
    (size,) = struct.unpack("<Q", head)
    with np.load(io.BytesIO(source.read(size))) as z:
        return {k: z[k] for k in z.files}


def write_message(sink, arrays: dict) -> None:
    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    sink.write(struct.pack("<Q", len(data)) + data)
    sink.flush()


def _since(t0: float) -> float:
    return round(time.perf_counter() - t0, 3)


class Worlds:
    """N crazyflow worlds at rest at their start poses, flown a control step at a time."""

    def __init__(self, req: dict) -> None:
        import numpy as np

        t0 = time.perf_counter()
        _configure_jax()
        import jax
        import jax.numpy as jnp
        from crazyflow import Sim
        from crazyflow.control import Control
        from crazyflow.sim import functional as F
        from crazyflow.sim.sim import rotor_vel_limits

        self.t_import = _since(t0)
        t0 = time.perf_counter()
        self.np, self.jnp, self.jax = np, jnp, jax
        start = np.asarray(req["start"], dtype=np.float32)
        n = len(start)
        freq, ctrl_freq = int(req["freq"]), int(req["ctrl_freq"])
        self.n, self.sub = n, freq // ctrl_freq
        sim = Sim(
            n_worlds=n,
            control=Control.state,
            drone=str(req["drone"]),
            dynamics=str(req["dynamics"]),
            freq=freq,
            state_freq=ctrl_freq,
            attitude_freq=freq,
        )
        p = sim.data.params
        self.mass = float(np.asarray(p.mass).ravel()[0])  # the model's, as the controller's
        self.drag = np.asarray(p.drag_matrix, dtype=float).reshape(3, 3)
        self.g = -float(np.asarray(p.gravity_vec).ravel()[2])
        self.ratio = thrust_ratio(sim) if bool(req["calibrate"]) else 1.0
        self.calibrate = bool(req["calibrate"])
        self.disturbed = bool(req["disturbed"])
        self.arm = float(np.asarray(p.L).ravel()[0])  # the model's rotor arm and mixing
        self.mixing = np.asarray(p.mixing_matrix, dtype=float)
        # the drawn drone of each world: mass and inertia on the physics, never the controller
        mass = self.mass + np.asarray(req["mass_offset"], dtype=float)
        J = np.asarray(p.J, dtype=float).reshape(3, 3)
        inertia = np.diag(J)[None] + np.asarray(req["inertia_offset"], dtype=float)
        if np.any(mass <= 0) or np.any(inertia <= 0):
            raise ValueError("a drawn mass or inertia is not positive")
        Js = np.zeros((n, 1, 3, 3))
        Js[:, 0] = J
        Js[:, 0, [0, 1, 2], [0, 1, 2]] = inertia
        params = p.replace(
            mass=jnp.asarray(mass.reshape(n, 1, 1), dtype=jnp.float32),
            J=jnp.asarray(Js, dtype=jnp.float32),
            J_inv=jnp.asarray(np.linalg.inv(Js), dtype=jnp.float32),
        )
        quat = np.asarray(req["quat0"], dtype=np.float32).reshape(n, 1, 4)
        states = sim.data.states.replace(
            pos=jnp.asarray(start.reshape(n, 1, 3)), quat=jnp.asarray(quat)
        )
        self.data = sim.data.replace(states=states, params=params)
        rpm_hi = rotor_vel_limits(sim.dynamics, sim.drone)[1]
        step1 = sim._step  # crazyflow's compiled step pipeline (one physics step per call here)
        sub, disturbed = self.sub, self.disturbed
        arm, mixing = self.arm, jnp.asarray(self.mixing[:2], dtype=jnp.float32)

        def control_step(data, xs):
            cmd, force, torque, tnoise = xs
            data = F.state_control(data, cmd[:, None, :])

            def physics_step(data, dist):
                if disturbed:  # world-frame force and torque, plus the rotors' thrust noise
                    f, t = dist
                    rot = _rotation(jnp, data.states.quat[:, 0])  # (N, 3, 3) body -> world
                    zb = rot[:, :, 2]
                    f = f + zb * jnp.sum(tnoise, axis=-1, keepdims=True)
                    tb = jnp.concatenate(
                        [arm * tnoise @ mixing.T, jnp.zeros((tnoise.shape[0], 1))], axis=-1
                    )
                    t = t + jnp.einsum("nij,nj->ni", rot, tb)
                    st = data.states.replace(force=f[:, None, :], torque=t[:, None, :])
                    data = data.replace(states=st)
                data = step1(data, n_steps=1)
                s = data.states
                sat = jnp.any(s.rotor_vel >= 0.999 * rpm_hi, axis=-1)
                return data, (s.pos[:, 0], s.quat[:, 0], s.vel[:, 0], s.ang_vel[:, 0], sat[:, 0])

            dists = (jnp.swapaxes(force, 0, 1), jnp.swapaxes(torque, 0, 1))
            return jax.lax.scan(physics_step, data, dists, length=sub)

        @jax.jit
        def flight(data, cmds, force, torque, tnoise):  # (N, T, ...) -> (T, sub, N, ...)
            xs = tuple(jnp.swapaxes(a, 0, 1) for a in (cmds, force, torque, tnoise))
            return jax.lax.scan(control_step, data, xs)

        self.flight = flight
        self.one = jax.jit(control_step)
        self.t_build = _since(t0)
        self.t_fly = 0.0

    def commands(self, cmds, ff_vel):
        """The commands as the controller must get them (`calibrate`): the acceleration asked
        of the thrust, cancelling the model's drag at `ff_vel` and scaled to the controller's
        thrust feed-forward (`thrust_ratio`)."""
        np = self.np
        cmds = np.array(cmds, dtype=np.float64)
        if self.calibrate:
            acc = (
                cmds[..., 6:9]
                - drag_force(self.drag, cmds[..., 6:9], cmds[..., 9:13], ff_vel, self.g) / self.mass
            )
            cmds[..., 6:9] = self.ratio * (acc + [0.0, 0.0, self.g]) - [0.0, 0.0, self.g]
        return cmds

    def _disturbances(self, req, lead: tuple):
        np = self.np
        if not self.disturbed:
            z = np.zeros((*lead, self.sub, 3))
            return z, z, np.zeros((*lead, 4))
        return req["force"], req["torque"], req["thrust_noise"]

    def batch(self, req) -> dict:
        np, jnp = self.np, self.jnp
        cmds = self.commands(req["cmds"], req["ff_vel"])
        n, steps = cmds.shape[:2]
        force, torque, tnoise = self._disturbances(req, (n, steps))
        t0 = time.perf_counter()
        args = [jnp.asarray(a, dtype=jnp.float32) for a in (cmds, force, torque, tnoise)]
        rec = [np.asarray(r) for r in self.flight(self.data, *args)[1]]  # blocks until done
        self.t_fly += time.perf_counter() - t0

        def per_world(a):  # (T, sub, N, ...) -> (N, T * sub, ...)
            return np.moveaxis(a, 2, 0).reshape(n, steps * self.sub, *a.shape[3:])

        return _states(np, [per_world(r) for r in rec])

    def step(self, req) -> dict:
        np, jnp = self.np, self.jnp
        cmds = self.commands(req["cmds"], req["ff_vel"])
        force, torque, tnoise = self._disturbances(req, (self.n,))
        t0 = time.perf_counter()
        args = [jnp.asarray(a, dtype=jnp.float32) for a in (cmds, force, torque, tnoise)]
        self.data, rec = self.one(self.data, tuple(args))
        rec = [np.moveaxis(np.asarray(r), 1, 0) for r in rec]  # (sub, N, ...) -> (N, sub, ...)
        self.t_fly += time.perf_counter() - t0
        return _states(np, rec)

    def info(self, t0: float) -> object:
        import jax

        info = {
            "import_s": self.t_import,
            "build_s": self.t_build,
            "compile_and_fly_s": round(self.t_fly, 3),
            "child_s": _since(t0),
            "worlds": self.n,
            "thrust_ratio": self.ratio,
            "jax": jax.__version__,
            "devices": len(jax.devices()),
        }
        return self.np.array(json.dumps(info))


def _states(np, rec) -> dict:
    pos, quat, vel, ang_vel, sat = rec
    return {
        "pos": pos.astype(np.float64),
        "quat": quat.astype(np.float64),
        "vel": vel.astype(np.float64),
        "ang_vel": ang_vel.astype(np.float64),
        "saturated": sat,
    }


def _rotation(xp, q):
    """(N, 3, 3) body -> world rotations of (N, 4) x, y, z, w quaternions."""
    x, y, z, w = (q[:, i] for i in range(4))
    return xp.stack(
        [
            xp.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            xp.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            xp.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def drag_force(drag, acc, quat, vel, g: float):
    """The model's drag force (world frame) at velocity `vel` for the attitude the controller
    will take to fly `acc` at the commanded yaw: thrust axis along acc + g (first_principles'
    drag is linear in the body-frame velocity, ``R D Rᵀ v``)."""
    import numpy as np

    zb = acc + [0.0, 0.0, g]
    zb = zb / np.maximum(np.linalg.norm(zb, axis=-1, keepdims=True), 1e-9)
    x, y, z, w = (quat[..., i] for i in range(4))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], -1)
    yb = np.cross(zb, xc)
    yb = yb / np.maximum(np.linalg.norm(yb, axis=-1, keepdims=True), 1e-9)
    xb = np.cross(yb, zb)
    rot = np.stack([xb, yb, zb], axis=-1)  # columns: body axes in the world
    v_body = np.einsum("...ji,...j->...i", rot, vel)
    return np.einsum("...ij,...j->...i", rot, v_body @ np.asarray(drag).T)


def thrust_ratio(sim) -> float:
    """The drone's mass over the thrust the state controller asks per unit of commanded
    acceleration: its feed-forward uses the controller's mass (0.0393 kg for cf21B_500, the
    drone is 0.0434) and maps thrust through the firmware's PWM scale (mass_thrust * 4 *
    thrust_max / pwm_max, 1.61), so raw commands ask ~1.46x the acceleration (and hover
    ~8 cm high). Commands scaled by this ratio get the acceleration they ask for."""
    import numpy as np

    p = sim.data.controls.state.params
    gain = float(p["mass_thrust"]) * 4 * float(p["thrust_max"]) / float(p["pwm_max"])
    return float(np.asarray(sim.data.params.mass).ravel()[0]) / (gain * float(p["mass"]))


def _configure_jax() -> None:
    """One CPU device and the persistent compilation cache (a later flight of the same shape
    skips most of the compile), unless the user chose otherwise."""
    os.environ.setdefault("XLA_FLAGS", "--xla_force_host_platform_device_count=1")
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    cache = os.environ.get("GATEPLAN_JAX_CACHE")
    if cache:
        import jax

        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


if __name__ == "__main__":
    sys.exit(main())
