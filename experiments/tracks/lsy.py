"""Reader for lsy_drone_racing level TOML (`[env.track]`), converted to the native model.

What a file means, as lsy_drone_racing describes its tracks:

- `[[env.track.gates]]` `pos` = the gate centre (x, y, z), `rpy` its orientation; a gate is
  crossed along its local +x axis, so the native yaw is rpy's yaw. Gates are 0.72 m outside with
  a 0.4 m opening: one gate type `lsy` (frame_width 0.16; frame_depth and support_radius 0.05,
  which the format does not state) with every centre height explicit.
- `[[env.track.obstacles]]` `pos` = (x, y, top): a pole 0.03 m in diameter as tall as its z.
- `[[env.track.drones]]` the start (`pos`, yaw from `rpy`); gateplan races one drone.
- `[env.track.safety_limits]` `pos_limit_low/high` the arena, its lower z raised to the ground.
- `env.track.gate_order` (optional, newer files): signed gate numbers, 1 = the first gate
  forward, -1 = the first gate backward. It becomes `order`; its gates become one-way, and a
  gate flown only backward has its yaw turned by pi.
- Gates are lsy's asset (`envs/assets/gate.xml`): the stand is their `gate_stand` box, 0.1 x
  0.1 m in plan and 1.0 m long, fixed to the frame under the bottom bar (half-sizes 0.05, 0.05,
  0.5 at 0.86 m below the centre). The frame is modelled as solid bars 0.16 m wide and 0.05 m
  deep around the 0.4 m opening, which contain their panels, frame tubes and ropes.
- `[env.randomizations.*]` with `fn = "uniform"` (offsets in [minval, maxval], drawn per
  trial, lsy's `randomize.py` semantics: added to the nominal value): `gate_pos` and `gate_rpy`
  (all three angles: a true gate is tilted) bound every gate's pose, `obstacle_pos` every
  pole's (its z moves the top), `drone_pos` and `drone_rpy` the start pose, `drone_mass`
  (kg) and `drone_inertia` (kg m^2, diagonal) the vehicle. `env.sensor_range` (default 0.7 m)
  is the range at which an object's true pose is seen. The "inflate" policy grows each part by
  the cover of its object's bounds (`collision.cover`).
- `[env.disturbances.action]` `fn = "normal"`, `scale`: normal noise on every command (the
  full-state setpoint); `[env.disturbances.dynamics]` `fn = "uniform"`: a force (N) on the
  body in the world frame, drawn each physics step (lsy's simulator inserts it before every
  integration step).
- `env.track.randomize = true` (random tracks, level 3 of lsy's table) states no rule to draw
  a track by; it is read and not modelled: one warning line, and the file's listed gates are
  raced with its other randomizations. Any other randomization or disturbance is a warning.

Other tables (`controller`, `deploy`, `sim`, the simulator keys of `env`) are simulator settings
and are not read. Optional top-level `name` and `description` are gateplan's own additions.
"""

from __future__ import annotations

import math
from pathlib import Path

from collision.track import (
    DEFAULT_SENSOR_RANGE,
    ZERO3,
    Arena,
    Gate,
    GateType,
    Margins,
    Obstacle,
    PoseBounds,
    Track,
    Uncertainty,
    VehicleBounds,
)
from experiments.safe_parse import shown
from experiments.tracks.errors import Problems
from experiments.tracks.fields import MAX_NAME, check_keys, number, string, vector
from experiments.tracks.inflation import covered_track

LSY_STAND_LENGTH = 1.0  # lsy's gate_stand box: half-size 0.5 m along the gate's z
LSY_GATE = GateType(
    center_height=1.195,
    opening=0.40,
    frame_width=0.16,
    frame_depth=0.05,
    support_radius=0.05,  # the stand's half-size in plan (a 0.1 x 0.1 m box)
    stand_length=LSY_STAND_LENGTH,
)
LSY_GATE_NAME = "lsy"
LSY_POLE_RADIUS = 0.015

TOP_KEYS = {"controller", "deploy", "sim", "env", "name", "description"}
TRACK_KEYS = {"randomize", "gate_order", "gates", "obstacles", "drones", "safety_limits"}
RANDOMIZATION_KEYS = {"fn", "kwargs"}


RANDOMIZATIONS = {  # name -> its kwargs' shape (None: a scalar)
    "gate_pos": (3,),
    "gate_rpy": (3,),
    "obstacle_pos": (3,),
    "drone_pos": (3,),
    "drone_rpy": (3,),
    "drone_mass": None,
    "drone_inertia": (3,),
}


def _uniform(p: Problems, r: dict, name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(minval, maxval) of the uniform randomization `name` (zeros when it is absent)."""
    shape = RANDOMIZATIONS[name]
    zero = (0.0,) * (shape[0] if shape else 1)
    if name not in r:
        return zero, zero
    where = f"env.randomizations.{name}"
    t = check_keys(p, r.get(name), where, RANDOMIZATION_KEYS)
    if t.get("fn") != "uniform":
        p.add(f"{where}.fn", f"only 'uniform' gives a bound, got {shown(t.get('fn'))}")
        return zero, zero
    kw = check_keys(p, t.get("kwargs", {}), f"{where}.kwargs", {"minval", "maxval"})
    if shape is None:
        lo = number(p, kw, "minval", f"{where}.kwargs")
        hi = number(p, kw, "maxval", f"{where}.kwargs")
        lo, hi = (None, None) if lo is None or hi is None else ((lo,), (hi,))
    else:
        lo = vector(p, kw, "minval", f"{where}.kwargs", shape)
        hi = vector(p, kw, "maxval", f"{where}.kwargs", shape)
    if lo is None or hi is None:
        return zero, zero
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        p.add(where, f"minval {list(lo)} must not exceed maxval {list(hi)}")
        return zero, zero
    return tuple(lo), tuple(hi)


def _disturbances(p: Problems, env: dict) -> tuple[float, tuple]:
    """(action noise scale, force bounds) of `[env.disturbances]`; others are warnings."""
    d = env.get("disturbances", {})
    if not isinstance(d, dict):
        p.add("env.disturbances", f"expected a table, got {type(d).__name__}")
        return 0.0, ZERO3
    noise, force = 0.0, ZERO3
    for mode, spec in d.items():
        where = f"env.disturbances.{mode}"
        if not isinstance(spec, dict):
            p.add(where, f"expected a table, got {type(spec).__name__}")
            continue
        fn = spec.get("fn")
        if mode == "action" and fn == "normal":
            check_keys(p, spec, where, {"fn", "scale"})
            noise = number(p, spec, "scale", where, default=1.0, nonneg=True) or 0.0
        elif mode == "dynamics" and fn == "uniform":
            check_keys(p, spec, where, RANDOMIZATION_KEYS)
            kw = check_keys(p, spec.get("kwargs", {}), f"{where}.kwargs", {"minval", "maxval"})
            lo = vector(p, kw, "minval", f"{where}.kwargs", (3,))
            hi = vector(p, kw, "maxval", f"{where}.kwargs", (3,))
            if lo is not None and hi is not None:
                if any(a > b for a, b in zip(lo, hi, strict=True)):
                    p.add(where, f"minval {list(lo)} must not exceed maxval {list(hi)}")
                else:
                    force = (tuple(lo), tuple(hi))
        else:
            p.warn(where, f"disturbance fn {shown(fn)} is not modelled (not applied)")
    return noise, force


def _uncertainty(p: Problems, env: dict, gates: int, poles: int) -> Uncertainty:
    """Every gate's and pole's pose bounds, the start's and the vehicle's, and the sensing
    range."""
    r = env.get("randomizations", {})
    if not isinstance(r, dict):
        p.add("env.randomizations", f"expected a table, got {type(r).__name__}")
        r = {}
    for name in r:
        if name not in RANDOMIZATIONS:
            p.warn(f"env.randomizations.{name}", "not modelled (not drawn)")
    g_lo, g_hi = _uniform(p, r, "gate_pos")
    rpy_lo, rpy_hi = _uniform(p, r, "gate_rpy")
    o_lo, o_hi = _uniform(p, r, "obstacle_pos")
    d_lo, d_hi = _uniform(p, r, "drone_pos")
    drpy_lo, drpy_hi = _uniform(p, r, "drone_rpy")
    m_lo, m_hi = _uniform(p, r, "drone_mass")
    i_lo, i_hi = _uniform(p, r, "drone_inertia")
    # PoseBounds order: x, y, z, yaw, roll, pitch
    gate = PoseBounds((*g_lo, rpy_lo[2], rpy_lo[0], rpy_lo[1]), (*g_hi, rpy_hi[2], *rpy_hi[:2]))
    pole = PoseBounds((*o_lo, 0.0), (*o_hi, 0.0))
    start = PoseBounds(
        (*d_lo, drpy_lo[2], drpy_lo[0], drpy_lo[1]), (*d_hi, drpy_hi[2], *drpy_hi[:2])
    )
    noise, force = _disturbances(p, env)
    vehicle = VehicleBounds(
        mass=(m_lo[0], m_hi[0]),
        inertia=(i_lo, i_hi),
        action_noise=noise,
        action_noise_on="setpoint",
        force=force,
        disturb_every="physics" if force != ZERO3 else "control",
    )
    sensor = number(p, env, "sensor_range", "env", default=DEFAULT_SENSOR_RANGE, positive=True)
    return Uncertainty(
        (gate,) * gates, (pole,) * poles, sensor or DEFAULT_SENSOR_RANGE, start, vehicle
    )


def read_lsy(path: str, data: dict) -> Track:
    p = Problems(path)
    check_keys(p, data, "", TOP_KEYS)
    name = string(p, data, "name", "", default=Path(path).stem[:MAX_NAME], max_len=MAX_NAME)
    description = string(p, data, "description", "", default="lsy_drone_racing level TOML")
    env = data.get("env")
    if env is None:
        p.add("env", "missing required table")
        p.raise_if_any()
    if not isinstance(env, dict):
        p.add("env", f"expected a table, got {type(env).__name__}")
        p.raise_if_any()
    if "track" not in env:
        p.add("env.track", "missing required table")
        p.raise_if_any()
    track = check_keys(p, env["track"], "env.track", TRACK_KEYS)
    if track.get("randomize", False) is True:
        p.warn(
            "env.track.randomize",
            "random tracks are not drawn (the file states no rule to draw one by): the "
            "listed gates and obstacles are raced, with the file's other randomizations",
        )
    elif not isinstance(track.get("randomize", False), bool):
        p.add("env.track.randomize", f"expected true or false, got {shown(track['randomize'])}")

    gates: list[Gate] = []
    rows = track.get("gates")
    if rows is None:
        p.add("env.track.gates", "missing required array of tables [[env.track.gates]]")
        rows = []
    elif not isinstance(rows, list) or not rows:
        p.add("env.track.gates", "expected a non-empty array of tables [[env.track.gates]]")
        rows = []
    for i, g in enumerate(rows):
        where = f"env.track.gates[{i}]"
        g = check_keys(p, g, where, {"pos", "rpy"})
        pos = vector(p, g, "pos", where, (3,))
        rpy = vector(p, g, "rpy", where, (3,))
        if pos is None or rpy is None:
            continue
        if rpy[0] != 0.0 or rpy[1] != 0.0:
            p.add(f"{where}.rpy", f"tilted gates are not supported (roll {rpy[0]}, pitch {rpy[1]})")
            continue
        if pos[2] <= 0:
            p.add(f"{where}.pos", f"gate centre height must be > 0, got {pos[2]}")
            continue
        gates.append(Gate(i + 1, pos, rpy[2], LSY_GATE_NAME, LSY_GATE))

    obstacles: list[Obstacle] = []
    rows = track.get("obstacles", [])
    if not isinstance(rows, list):
        p.add("env.track.obstacles", "expected an array of tables [[env.track.obstacles]]")
        rows = []
    for i, o in enumerate(rows):
        where = f"env.track.obstacles[{i}]"
        o = check_keys(p, o, where, {"pos", "rpy"})
        pos = vector(p, o, "pos", where, (3,))
        if pos is None:
            continue
        if pos[2] <= 0:
            p.add(f"{where}.pos", f"pole height (z) must be > 0, got {pos[2]}")
            continue
        obstacles.append(Obstacle((pos[0], pos[1]), LSY_POLE_RADIUS, pos[2]))

    start, start_yaw = None, 0.0
    drones = track.get("drones")
    if drones is None:
        p.add("env.track.drones", "missing required array of tables [[env.track.drones]]")
    elif not isinstance(drones, list) or len(drones) != 1:
        n = len(drones) if isinstance(drones, list) else drones
        p.add(
            "env.track.drones", f"expected exactly one drone (gateplan races one), got {shown(n)}"
        )
    else:
        d = check_keys(p, drones[0], "env.track.drones[0]", {"pos", "rpy", "vel", "ang_vel"})
        start = vector(p, d, "pos", "env.track.drones[0]", (3,))
        rpy = vector(p, d, "rpy", "env.track.drones[0]", (3,), default=(0.0, 0.0, 0.0))
        start_yaw = rpy[2] if rpy else 0.0

    arena = None
    if "safety_limits" not in track:
        p.add("env.track.safety_limits", "missing required table (the arena)")
    else:
        lim = check_keys(
            p,
            track["safety_limits"],
            "env.track.safety_limits",
            {"pos_limit_low", "pos_limit_high"},
        )
        low = vector(p, lim, "pos_limit_low", "env.track.safety_limits", (3,))
        high = vector(p, lim, "pos_limit_high", "env.track.safety_limits", (3,))
        if low and high:
            low = (low[0], low[1], max(low[2], 0.0))  # the ground: files allow z down to -1e-3
            if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
                p.add(
                    "env.track.safety_limits",
                    f"pos_limit_low {list(low)} must be below pos_limit_high {list(high)}",
                )
            else:
                arena = Arena(low, high)

    order = tuple(g.id for g in gates)
    if "gate_order" in track:
        raw = track["gate_order"]
        ids = {g.id for g in gates}
        if (
            not isinstance(raw, list)
            or not raw
            or not all(
                isinstance(x, int) and not isinstance(x, bool) and abs(x) in ids for x in raw
            )
        ):
            p.add(
                "env.track.gate_order",
                f"expected signed gate numbers 1..{len(rows)} (or their negatives), "
                f"got {shown(raw)}",
            )
        else:
            signs: dict[int, set[int]] = {}
            for x in raw:
                signs.setdefault(abs(x), set()).add(1 if x > 0 else -1)
            both = sorted(k for k, s in signs.items() if len(s) == 2)
            if both:
                p.add(
                    "env.track.gate_order",
                    f"gate(s) {both} flown in both directions: a gateplan gate has one",
                )
            order = tuple(abs(x) for x in raw)
            flipped = []
            for g in gates:
                s = signs.get(g.id)
                if s is None:
                    flipped.append(g)
                    continue
                yaw = g.yaw + math.pi if s == {-1} else g.yaw
                flipped.append(Gate(g.id, g.center, yaw, g.type_name, g.kind, one_way=True))
            gates = flipped

    uncertainty = _uncertainty(p, env, len(gates), len(obstacles))
    return covered_track(
        p,
        Margins(),
        name=name,
        description=description,
        arena=arena,
        start_pos=start,
        start_yaw=start_yaw,
        goal=None,
        gates=tuple(gates),
        obstacles=tuple(obstacles),
        order=order,
        source=path,
        uncertainty=uncertainty,
    )
