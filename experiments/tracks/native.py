"""Reader for gateplan's native TOML track format (TRACK_FORMAT.md beside it is the contract)."""

from __future__ import annotations

from collision.track import (
    DEFAULT_SENSOR_RANGE,
    PREDEFINED_GATE_TYPES,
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
from experiments.safe_parse import load_toml, shown
from experiments.tracks.errors import Problems, TrackError
from experiments.tracks.fields import (
    MAX_NAME,
    MISSING,
    boolean,
    check_keys,
    integer,
    number,
    string,
    vector,
)
from experiments.tracks.inflation import covered_track

TOP_KEYS = {
    "name",
    "description",
    "order",
    "takeoff_height",
    "arena",
    "start",
    "vehicle",
    "goal",
    "margins",
    "gate_types",
    "gates",
    "obstacles",
    "uncertainty",
}
UNCERTAINTY_KEYS = {
    "sensor_range",
    "gate_pos",
    "gate_yaw",
    "gate_roll",
    "gate_pitch",
    "obstacle_pos",
    "start_low",
    "start_high",
    "same_draw_every_trial",
}
VEHICLE_KEYS = {
    "mass",
    "inertia_low",
    "inertia_high",
    "action_noise",
    "action_noise_on",
    "force_low",
    "force_high",
    "torque_low",
    "torque_high",
    "disturb_every",
}
GATE_TYPE_KEYS = {"center_height", "opening", "frame_width", "frame_depth", "support_radius"}
OPTIONAL_GATE_TYPE_KEYS = {"stand_length"}


def parse_toml(path: str) -> dict:
    """Parse a TOML track file, bounded (`experiments.safe_parse`); any problem is a TrackError."""
    return load_toml(path, "track file", TrackError)


def read_native(path: str, data: dict | None = None) -> Track:
    data = parse_toml(path) if data is None else data
    p = Problems(path)
    check_keys(p, data, "", TOP_KEYS)
    name = string(p, data, "name", "", max_len=MAX_NAME)
    description = string(p, data, "description", "", default="")
    takeoff = number(p, data, "takeoff_height", "", default=None, positive=True)

    arena_t = check_keys(p, data.get("arena", {}), "arena", {"low", "high"})
    if "arena" not in data:
        p.add("arena", "missing required table")
    has_arena = isinstance(data.get("arena"), dict)
    low = vector(p, arena_t, "low", "arena", (3,)) if has_arena else None
    high = vector(p, arena_t, "high", "arena", (3,)) if has_arena else None
    if low and high and any(lo >= hi for lo, hi in zip(low, high, strict=True)):
        p.add("arena", f"low {list(low)} must be below high {list(high)} on every axis")

    start_t = check_keys(p, data.get("start", {}), "start", {"pos", "yaw"})
    if "start" not in data:
        p.add("start", "missing required table")
    has_start = isinstance(data.get("start"), dict)
    start = vector(p, start_t, "pos", "start", (3,)) if has_start else None
    start_yaw = number(p, start_t, "yaw", "start", default=0.0)

    goal = None
    if "goal" in data:
        goal_t = check_keys(p, data["goal"], "goal", {"pos"})
        goal = vector(p, goal_t, "pos", "goal", (3,)) if isinstance(data["goal"], dict) else None

    m_t = check_keys(
        p,
        data.get("margins", {}),
        "margins",
        {"safety", "obstacle_uncertainty", "gate_uncertainty"},
    )
    d = Margins()
    margins = Margins(
        number(p, m_t, "safety", "margins", default=d.safety, nonneg=True) or 0.0,
        number(p, m_t, "obstacle_uncertainty", "margins", default=0.0, nonneg=True) or 0.0,
        number(p, m_t, "gate_uncertainty", "margins", default=0.0, nonneg=True) or 0.0,
    )
    has_u = "uncertainty" in data
    u_t = check_keys(p, data.get("uncertainty", {}), "uncertainty", UNCERTAINTY_KEYS)
    sensor = (
        number(p, u_t, "sensor_range", "uncertainty", default=DEFAULT_SENSOR_RANGE, positive=True)
        or DEFAULT_SENSOR_RANGE
    )
    if has_u:
        gp = vector(p, u_t, "gate_pos", "uncertainty", (3,), default=(0.0, 0.0, 0.0))
        gy = number(p, u_t, "gate_yaw", "uncertainty", default=0.0, nonneg=True) or 0.0
        gr = number(p, u_t, "gate_roll", "uncertainty", default=0.0, nonneg=True) or 0.0
        gpi = number(p, u_t, "gate_pitch", "uncertainty", default=0.0, nonneg=True) or 0.0
        op = vector(p, u_t, "obstacle_pos", "uncertainty", (2, 3), default=(0.0, 0.0))
        gate_default = _bounds(p, (*(gp or (0, 0, 0)), gy, gr, gpi), "uncertainty.gate_pos")
        pole_default = _bounds(
            p, (*(op or (0, 0)), 0.0, 0.0)[:3] + (0.0,), "uncertainty.obstacle_pos"
        )
    else:  # the margins' uncertainty as a bound on x and y
        gu, ou = margins.gate_uncertainty, margins.obstacle_uncertainty
        gate_default = PoseBounds.symmetric(gu, gu)
        pole_default = PoseBounds.symmetric(ou, ou)
    gate_bounds: list[PoseBounds] = []
    pole_bounds: list[PoseBounds] = []

    types = dict(PREDEFINED_GATE_TYPES)
    gt_t = data.get("gate_types", {})
    if not isinstance(gt_t, dict):
        p.add("gate_types", "expected a table of gate types")
        gt_t = {}
    for tname, tdef in gt_t.items():
        where = f"gate_types.{tname}"
        tdef = check_keys(p, tdef, where, GATE_TYPE_KEYS | OPTIONAL_GATE_TYPE_KEYS)
        base = types.get(tname)
        vals = {}
        for key in sorted(GATE_TYPE_KEYS):
            default = getattr(base, key) if base else MISSING
            v = number(p, tdef, key, where, default=default, positive=True)
            vals[key] = v
        if all(v is not None for v in vals.values()):
            stand = number(
                p,
                tdef,
                "stand_length",
                where,
                default=base.stand_length if base else None,
                positive=True,
            )
            types[tname] = GateType(**vals, stand_length=stand)

    gates: list[Gate] = []
    gates_t = data.get("gates", [])
    if "gates" not in data:
        p.add("gates", "missing required array of tables [[gates]]")
    elif not isinstance(gates_t, list) or not gates_t:
        p.add("gates", "expected a non-empty array of tables [[gates]]")
        gates_t = []
    seen: set[int] = set()
    for i, g in enumerate(gates_t):
        where = f"gates[{i}]"
        g = check_keys(p, g, where, {"id", "pos", "yaw", "type", "one_way", "uncertainty"})
        gb = _own_bounds(p, g, where, (4,), gate_default)
        gid = integer(p, g, "id", where)
        if gid is not None:
            if gid in seen:
                p.add(f"{where}.id", f"duplicate gate id {gid}")
            seen.add(gid)
        pos = vector(p, g, "pos", where, (2, 3))
        yaw = number(p, g, "yaw", where)
        tname = string(p, g, "type", where, default="tall")
        one_way = boolean(p, g, "one_way", where, False)
        kind = types.get(tname) if tname is not None else None
        if tname is not None and kind is None:
            p.add(f"{where}.type", f"unknown gate type {shown(tname)} (known: {', '.join(types)})")
        if None in (gid, pos, yaw, kind):
            continue
        z = pos[2] if len(pos) == 3 else kind.center_height
        gates.append(Gate(gid, (pos[0], pos[1], z), yaw, tname, kind, one_way))
        gate_bounds.append(gb)

    obstacles: list[Obstacle] = []
    obs_t = data.get("obstacles", [])
    if not isinstance(obs_t, list):
        p.add("obstacles", "expected an array of tables [[obstacles]]")
        obs_t = []
    for i, o in enumerate(obs_t):
        where = f"obstacles[{i}]"
        o = check_keys(p, o, where, {"pos", "radius", "height", "uncertainty"})
        ob = _own_bounds(p, o, where, (2, 3), pole_default)
        pos = vector(p, o, "pos", where, (2,))
        r = number(p, o, "radius", where, default=0.05, positive=True)
        h = number(p, o, "height", where, default=1.05, positive=True)
        if None not in (pos, r, h):
            obstacles.append(Obstacle((pos[0], pos[1]), r, h))
            pole_bounds.append(ob)

    order: tuple[int, ...] = ()
    if "order" in data:
        raw = data["order"]
        if (
            not isinstance(raw, list)
            or not raw
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in raw)
        ):
            p.add("order", f"expected a non-empty list of gate ids, got {shown(raw)}")
        else:
            for x in raw:
                if x not in seen:
                    p.add("order", f"gate id {x} is not defined in [[gates]]")
            order = tuple(raw)

    zero6 = (0.0,) * 6
    s_lo = vector(p, u_t, "start_low", "uncertainty", (6,), default=zero6) or zero6
    s_hi = vector(p, u_t, "start_high", "uncertainty", (6,), default=zero6) or zero6
    if any(a > b for a, b in zip(s_lo, s_hi, strict=True)):
        p.add("uncertainty.start_low", "must not exceed start_high on any axis")
        s_lo = s_hi = zero6
    same = boolean(p, u_t, "same_draw_every_trial", "uncertainty", False)
    uncertainty = Uncertainty(
        tuple(gate_bounds),
        tuple(pole_bounds),
        sensor,
        PoseBounds(s_lo, s_hi),
        _vehicle(p, data),
        per_trial=not same,
    )
    # the inflate policy grows each part by the cover of its bounds (`collision.cover`), and
    # at least by the margins' scalar uncertainty; the scalar for gates is raised to the
    # largest cover of any gate's bars (`experiments.tracks.inflation`)
    return covered_track(
        p,
        margins,
        name=name,
        description=description,
        arena=Arena(low, high),
        start_pos=start,
        start_yaw=start_yaw,
        goal=goal,
        gates=tuple(gates),
        obstacles=tuple(obstacles),
        order=order,
        takeoff_height=takeoff,
        source=path,
        uncertainty=uncertainty,
    )


def _range3(p: Problems, t: dict, name: str) -> tuple:
    zero = (0.0, 0.0, 0.0)
    lo = vector(p, t, f"{name}_low", "vehicle", (3,), default=zero) or zero
    hi = vector(p, t, f"{name}_high", "vehicle", (3,), default=zero) or zero
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        p.add(f"vehicle.{name}_low", f"must not exceed {name}_high on any axis")
        return zero, zero
    return tuple(lo), tuple(hi)


def _vehicle(p: Problems, data: dict) -> VehicleBounds:
    """The optional [vehicle] table: mass / inertia offsets, action noise, disturbances."""
    t = check_keys(p, data.get("vehicle", {}), "vehicle", VEHICLE_KEYS)
    mass = vector(p, t, "mass", "vehicle", (2,), default=(0.0, 0.0)) or (0.0, 0.0)
    if mass[0] > mass[1]:
        p.add("vehicle.mass", f"expected [low, high] with low <= high, got {list(mass)}")
        mass = (0.0, 0.0)
    on = string(p, t, "action_noise_on", "vehicle", default="setpoint")
    if on not in ("setpoint", "thrust"):
        p.add("vehicle.action_noise_on", f"expected 'setpoint' or 'thrust', got {shown(on)}")
        on = "setpoint"
    every = string(p, t, "disturb_every", "vehicle", default="control")
    if every not in ("control", "physics"):
        p.add("vehicle.disturb_every", f"expected 'control' or 'physics', got {shown(every)}")
        every = "control"
    return VehicleBounds(
        mass=tuple(mass),
        inertia=_range3(p, t, "inertia"),
        action_noise=number(p, t, "action_noise", "vehicle", default=0.0, nonneg=True) or 0.0,
        action_noise_on=on,
        force=_range3(p, t, "force"),
        torque=_range3(p, t, "torque"),
        disturb_every=every,
    )


def _bounds(p: Problems, values, where: str) -> PoseBounds:
    """+-bounds on x, y, z, yaw, roll, pitch (each >= 0)."""
    vals = [float(v) for v in values]
    if any(v < 0 for v in vals):
        p.add(where, f"bounds must be >= 0 (they are +- offsets), got {vals}")
        return PoseBounds()
    return PoseBounds.symmetric(*vals)


def _own_bounds(
    p: Problems, table: dict, where: str, sizes: tuple[int, ...], default: PoseBounds
) -> PoseBounds:
    """An object's own `uncertainty = [x, y(, z(, yaw))]` (+- bounds), else the default."""
    if "uncertainty" not in table:
        return default
    v = vector(p, table, "uncertainty", where, sizes)
    if v is None:
        return default
    return _bounds(p, (*v, 0.0, 0.0, 0.0)[:4], f"{where}.uncertainty")
