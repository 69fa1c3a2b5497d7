"""The crazyflow side of a flight, in its own process: N worlds, state commands in, states out.

Run as a script (``python .../crazyflow_child.py``) by `experiments.flight.crazyflow_flight`,
with ``SCIPY_ARRAY_API=1`` in its environment (crazyflow needs it before SciPy is imported, so
it never runs in the user's own process). It imports numpy, JAX and crazyflow only, nothing of
gateplan: the request is an ``.npz`` on stdin, the answer an ``.npz`` on stdout.

Request: ``cmds`` (N, T, 16) float, crazyflow's full-state command per world and control step
([pos, vel, acc, quat xyzw, body rates]); ``start`` (N, 3) the resting positions; ``freq`` and
``ctrl_freq`` (Hz); ``drone`` and ``dynamics`` (crazyflow names). Answer: per physics step
``pos``, ``quat``, ``vel``, ``ang_vel`` (N, T * freq / ctrl_freq, 3|4) and ``saturated`` (a
rotor at its speed limit), and ``info``.

The whole flight is one compiled ``lax.scan`` over control steps (each: stage the command,
``freq / ctrl_freq`` physics steps), so N worlds cost one compile and one call.
"""

from __future__ import annotations

import io
import json
import os
import sys
import time


def main() -> int:
    if os.environ.get("SCIPY_ARRAY_API") != "1":
        print("crazyflow_child: SCIPY_ARRAY_API=1 must be set", file=sys.stderr)
        return 2
    answer = os.fdopen(os.dup(1), "wb")  # the answer's channel; what the libraries print
    os.dup2(2, 1)  # ("Failed to import warp", ...) goes to stderr instead
    import numpy as np

    req = np.load(io.BytesIO(sys.stdin.buffer.read()))
    t0 = time.perf_counter()
    out = fly(
        req["cmds"],
        req["start"],
        int(req["freq"]),
        int(req["ctrl_freq"]),
        str(req["drone"]),
        str(req["dynamics"]),
        bool(req["calibrate"]),
    )
    out["info"] = np.array(json.dumps({**json.loads(str(out["info"])), "child_s": _since(t0)}))
    buf = io.BytesIO()
    np.savez(buf, **out)
    answer.write(buf.getvalue())
    answer.close()
    return 0


def _since(t0: float) -> float:
    return round(time.perf_counter() - t0, 3)


def fly(
    cmds, start, freq: int, ctrl_freq: int, drone: str, dynamics: str, calibrate: bool = True
) -> dict:
    """Fly every world's command sequence from rest at `start`; the states of every physics
    step. `calibrate`: rescale the commanded acceleration so that the state controller's
    thrust feed-forward is the drone's (`thrust_ratio`)."""
    import numpy as np

    t0 = time.perf_counter()
    _configure_jax()
    import jax
    import jax.numpy as jnp
    from crazyflow import Sim
    from crazyflow.control import Control
    from crazyflow.sim import functional as F
    from crazyflow.sim.sim import rotor_vel_limits

    t_import = _since(t0)
    n, steps, _ = cmds.shape
    sub = freq // ctrl_freq
    t0 = time.perf_counter()
    sim = Sim(
        n_worlds=n,
        control=Control.state,
        drone=drone,
        dynamics=dynamics,
        freq=freq,
        state_freq=ctrl_freq,
        attitude_freq=freq,
    )
    states = sim.data.states
    pos = jnp.asarray(np.asarray(start, dtype=np.float32).reshape(n, 1, 3))
    data = sim.data.replace(states=states.replace(pos=pos))
    rpm_hi = rotor_vel_limits(sim.dynamics, sim.drone)[1]
    ratio = thrust_ratio(sim) if calibrate else 1.0
    g = -float(np.asarray(sim.data.params.gravity_vec).ravel()[2])
    cmds = np.array(cmds, dtype=np.float64)
    cmds[..., 6:9] = ratio * (cmds[..., 6:9] + [0.0, 0.0, g]) - [0.0, 0.0, g]
    step1 = sim._step  # crazyflow's compiled step pipeline (one physics step per call here)
    t_build = _since(t0)

    def control_step(data, cmd):
        data = F.state_control(data, cmd[:, None, :])

        def physics_step(data, _):
            data = step1(data, n_steps=1)
            s = data.states
            sat = jnp.any(s.rotor_vel >= 0.999 * rpm_hi, axis=-1)
            return data, (s.pos[:, 0], s.quat[:, 0], s.vel[:, 0], s.ang_vel[:, 0], sat[:, 0])

        return jax.lax.scan(physics_step, data, length=sub)

    @jax.jit
    def flight(data, cmds):
        return jax.lax.scan(control_step, data, jnp.swapaxes(cmds, 0, 1))[1]

    t0 = time.perf_counter()
    rec = flight(data, jnp.asarray(cmds, dtype=jnp.float32))
    rec = [np.asarray(r) for r in rec]  # (T, sub, N, ...) -> blocks until done
    t_fly = _since(t0)

    def per_world(a):  # (T, sub, N, ...) -> (N, T * sub, ...)
        return np.moveaxis(a, 2, 0).reshape(n, steps * sub, *a.shape[3:])

    pos, quat, vel, ang_vel, sat = (per_world(r) for r in rec)
    info = {
        "import_s": t_import,
        "build_s": t_build,
        "compile_and_fly_s": t_fly,
        "worlds": n,
        "thrust_ratio": ratio,
        "jax": jax.__version__,
        "devices": len(jax.devices()),
    }
    return {
        "pos": pos.astype(np.float64),
        "quat": quat.astype(np.float64),
        "vel": vel.astype(np.float64),
        "ang_vel": ang_vel.astype(np.float64),
        "saturated": sat,
        "info": np.array(json.dumps(info)),
    }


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
