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
- `[env.randomizations.gate_pos]`, `gate_rpy` (its yaw column) and `obstacle_pos` with
  `fn = "uniform"` become every gate's and pole's `PoseBounds` (the true pose of each object is
  drawn from them per trial; a pole's z bound moves its top), and `env.sensor_range` (default
  0.7 m) the range at which an object's true pose is seen. For the "inflate" policy they also
  become `gate_uncertainty` (largest |bound| over x, y, z) and `obstacle_uncertainty` (largest
  |bound| over x, y). Roll and pitch randomizations of gates are not modelled (gateplan's gates
  stand upright), nor the drone's start, mass, inertia and disturbance randomizations.

Other tables (`controller`, `deploy`, `sim`, the simulator keys of `env`) are simulator settings
and are not read. Optional top-level `name` and `description` are gateplan's own additions.
"""

from __future__ import annotations

import math
from pathlib import Path

from collision.track import (
    DEFAULT_SENSOR_RANGE,
    Arena,
    Gate,
    GateType,
    Margins,
    Obstacle,
    PoseBounds,
    Track,
    Uncertainty,
)
from experiments.safe_parse import shown
from experiments.tracks.errors import Problems
from experiments.tracks.fields import MAX_NAME, check_keys, number, string, vector

LSY_GATE = GateType(
    center_height=1.195, opening=0.40, frame_width=0.16, frame_depth=0.05, support_radius=0.05
)
LSY_GATE_NAME = "lsy"
LSY_POLE_RADIUS = 0.015

TOP_KEYS = {"controller", "deploy", "sim", "env", "name", "description"}
TRACK_KEYS = {"randomize", "gate_order", "gates", "obstacles", "drones", "safety_limits"}
RANDOMIZATION_KEYS = {"fn", "kwargs"}


def _uniform(p: Problems, r: dict, name: str) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(minval, maxval) of the uniform randomization `name` (zeros when it is absent)."""
    zero = (0.0, 0.0, 0.0)
    if name not in r:
        return zero, zero
    where = f"env.randomizations.{name}"
    t = check_keys(p, r.get(name), where, RANDOMIZATION_KEYS)
    if t.get("fn") != "uniform":
        p.add(f"{where}.fn", f"only 'uniform' gives a bound on the pose, got {shown(t.get('fn'))}")
        return zero, zero
    kw = check_keys(p, t.get("kwargs", {}), f"{where}.kwargs", {"minval", "maxval"})
    lo = vector(p, kw, "minval", f"{where}.kwargs", (3,))
    hi = vector(p, kw, "maxval", f"{where}.kwargs", (3,))
    if lo is None or hi is None:
        return zero, zero
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        p.add(where, f"minval {list(lo)} must not exceed maxval {list(hi)}")
        return zero, zero
    return tuple(lo), tuple(hi)


def _uncertainty(p: Problems, env: dict, gates: int, poles: int) -> tuple[Uncertainty, Margins]:
    """Every gate's and pole's pose bounds and the sensing range; the inflate policy's margins
    (largest |bound| on x, y, z for gates, on x, y for poles)."""
    r = env.get("randomizations", {})
    if not isinstance(r, dict):
        p.add("env.randomizations", f"expected a table, got {type(r).__name__}")
        r = {}
    g_lo, g_hi = _uniform(p, r, "gate_pos")
    rpy_lo, rpy_hi = _uniform(p, r, "gate_rpy")
    o_lo, o_hi = _uniform(p, r, "obstacle_pos")
    gate = PoseBounds((*g_lo, rpy_lo[2]), (*g_hi, rpy_hi[2]))
    pole = PoseBounds((*o_lo, 0.0), (*o_hi, 0.0))
    sensor = number(p, env, "sensor_range", "env", default=DEFAULT_SENSOR_RANGE, positive=True)
    u = Uncertainty((gate,) * gates, (pole,) * poles, sensor or DEFAULT_SENSOR_RANGE)
    return u, Margins(Margins().safety, pole.position_bound(2), gate.position_bound(3))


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

    uncertainty, margins = _uncertainty(p, env, len(gates), len(obstacles))

    p.raise_if_any()
    return Track(
        name=name,
        description=description,
        arena=arena,
        start_pos=start,
        start_yaw=start_yaw,
        goal=None,
        gates=tuple(gates),
        obstacles=tuple(obstacles),
        order=order,
        margins=margins,
        source=path,
        uncertainty=uncertainty,
    )
