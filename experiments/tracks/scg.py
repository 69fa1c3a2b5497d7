"""Reader for safe-control-gym competition YAML (the AER1217 course project's own format).

What a file means, as safe-control-gym's quadrotor environment builds the scene:

- `quadrotor_config.gates` rows `[x, y, z, r, p, yaw, type]`, type 0 = tall, 1 = low. The
  environment spawns a gate at (x, y, z + h) with h = 1.0 (tall) or 0.525 (low), so the z column
  is an offset on the type's height (0 in every course file). A gate with yaw psi has its bars
  along (cos psi, sin psi, 0): the native yaw (the direction of flight) is psi + pi/2.
- `obstacles` rows `[x, y, z, r, p, y]`: the course's pole (radius 0.05 m, 1.05 m tall) standing
  on the ground at (x, y).
- `init_state` (init_x, init_y, init_z, init_psi, ...): the start; `task_info.stabilization_goal`
  the goal; the state `bounded_constraint` on x, y, z (state dims 0, 2, 4) the arena, its lower z
  raised to the ground (course files say -0.1).
- `gates_and_obstacles_randomization_info` (uniform low/high, used when
  `randomized_gates_and_obstacles` is true) becomes every gate's and pole's `PoseBounds`:
  safe-control-gym's `Quadrotor.reset` draws three values from that distribution per object,
  the x and y offsets and a yaw offset, so a gate turns by up to the same bound in radians (a
  pole's turn leaves its cylinder as it is). The "inflate" policy grows each part by the cover
  of those bounds (`collision.cover`). The format has no sensing range: lsy's 0.7 m applies.
- `init_state_randomization_info` (with `randomized_init`): uniform offsets on init_x, init_y,
  init_z, init_phi, init_theta, init_psi bound the start pose (offsets on the velocities and
  rates are not modelled: a warning); `inertial_prop_randomization_info` (with
  `randomized_inertial_prop`): offsets on M (kg) and Ixx, Iyy, Izz.
- `disturbances.action` `white_noise` `std`: normal noise on each rotor's commanded thrust (N,
  safe-control-gym's input), drawn each control step; `disturbances.dynamics` `uniform`
  `low`/`high`: a force (N) on the body in the world frame, drawn each control step. Other
  disturbances are a warning.
- `reseed_on_reset: true` re-seeds the generator at every episode (`BenchmarkEnv.before_reset`),
  so every episode draws the same: every trial of a seed flies trial 0's draw.

Gate ids are 1.. in file order, the order is the file order, safety is the native default.
Optional top-level `name` and `description` are gateplan's own additions (the default name is
the file's stem); safe-control-gym ignores them.
"""

from __future__ import annotations

import math
from pathlib import Path

from collision.track import (
    EXACT,
    PREDEFINED_GATE_TYPES,
    ZERO3,
    Arena,
    Gate,
    Margins,
    Obstacle,
    PoseBounds,
    Track,
    Uncertainty,
    VehicleBounds,
)
from experiments.safe_parse import load_yaml, shown
from experiments.tracks.errors import Problems, TrackError
from experiments.tracks.fields import LIMIT, MAX_NAME, check_keys, in_range, string
from experiments.tracks.inflation import covered_track

SCG_POLE_RADIUS = 0.05
SCG_POLE_HEIGHT = 1.05
GATE_TYPES = {0: "tall", 1: "low"}

TOP_KEYS = {"quadrotor_config", "num_episodes", "use_firmware", "verbose", "name", "description"}
TRACK_KEYS = {
    "gates",
    "obstacles",
    "init_state",
    "task_info",
    "constraints",
    "randomized_gates_and_obstacles",
    "gates_and_obstacles_randomization_info",
}
# Simulator settings safe-control-gym's Quadrotor / BenchmarkEnv accept: known, not ours to read.
SIM_KEYS = {
    "seed",
    "reseed_on_reset",
    "gui",
    "camera_view",
    "ctrl_freq",
    "pyb_freq",
    "episode_len_sec",
    "done_on_violation",
    "done_on_completion",
    "done_on_collision",
    "done_on_out_of_bound",
    "cost",
    "task",
    "randomized_init",
    "init_state_randomization_info",
    "randomized_inertial_prop",
    "inertial_prop_randomization_info",
    "inertial_prop",
    "prior_prop",
    "disturbances",
    "adversary_disturbance",
    "adversary_disturbance_offset",
    "adversary_disturbance_scale",
    "quad_type",
    "info_in_reset",
    "normalized_rl_action_space",
    "norm_act_scale",
    "obs_goal_horizon",
    "rew_state_weight",
    "rew_act_weight",
    "rew_exponential",
    "info_mse_metric_state_weight",
    "use_constraint_penalty",
    "constraint_penalty",
    "physics",
    "output_dir",
    "verbose",
    "record",
    "use_firmware",
}
INIT_KEYS = {
    "init_x",
    "init_x_dot",
    "init_y",
    "init_y_dot",
    "init_z",
    "init_z_dot",
    "init_phi",
    "init_theta",
    "init_psi",
    "init_p",
    "init_q",
    "init_r",
}
STATE_DIMS = 12  # x, x_dot, y, y_dot, z, z_dot, phi, theta, psi, p, q, r
POSITION_DIMS = (0, 2, 4)


def _num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and in_range(x)


def _row(p: Problems, row, key: str, length: int) -> list[float] | None:
    if not isinstance(row, list) or len(row) != length:
        p.add(key, f"expected a row of {length} numbers, got {shown(row)}")
        return None
    for i, x in enumerate(row):
        if not _num(x):
            p.add(f"{key}[{i}]", f"expected a finite number within +-{LIMIT:g}, got {shown(x)}")
            return None
    return [float(x) for x in row]


def parse_yaml(path: str) -> dict:
    """Parse a YAML track file, bounded (`experiments.safe_parse`: C loader, no aliases)."""
    data = load_yaml(path, "track file", TrackError)
    if not isinstance(data, dict):
        raise TrackError(
            f"{path}: expected a YAML mapping at the top level, got {type(data).__name__}"
        )
    return data


def _arena(p: Problems, constraints) -> Arena | None:
    key = "quadrotor_config.constraints"
    if not isinstance(constraints, list):
        p.add(key, "expected a list of constraints (the state bounded_constraint is the arena)")
        return None
    for i, c in enumerate(constraints):
        if not isinstance(c, dict):
            p.add(f"{key}[{i}]", f"expected a mapping, got {shown(c)}")
            return None
        if c.get("constrained_variable") != "state" or c.get("constraint_form") != (
            "bounded_constraint"
        ):
            continue
        where = f"{key}[{i}]"
        dims = c.get("active_dims", list(range(STATE_DIMS)))
        if not isinstance(dims, list) or not all(
            isinstance(d, int) and not isinstance(d, bool) for d in dims
        ):
            p.add(f"{where}.active_dims", f"expected a list of state indices, got {shown(dims)}")
            return None
        bounds = {}
        for side in ("lower_bounds", "upper_bounds"):
            b = c.get(side)
            if b is None:
                p.add(f"{where}.{side}", "missing required key")
                return None
            row = _row(p, b, f"{where}.{side}", len(dims))
            if row is None:
                return None
            bounds[side] = dict(zip(dims, row, strict=True))
        missing = [d for d in POSITION_DIMS if d not in bounds["lower_bounds"]]
        if missing:
            p.add(f"{where}.active_dims", f"must bound x, y and z (state dims 0, 2, 4), got {dims}")
            return None
        low = [bounds["lower_bounds"][d] for d in POSITION_DIMS]
        high = [bounds["upper_bounds"][d] for d in POSITION_DIMS]
        low[2] = max(low[2], 0.0)  # the ground: course files allow z down to -0.1
        if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
            p.add(where, f"lower bounds {low} must be below upper bounds {high} on x, y, z")
            return None
        return Arena(tuple(low), tuple(high))
    p.add(key, "no state bounded_constraint on x, y, z (the arena)")
    return None


def _uncertainty(p: Problems, qc: dict) -> tuple[PoseBounds, PoseBounds]:
    """(gate, obstacle) pose bounds from the randomization info, if it is used: the uniform
    [low, high] offset on x and y of every gate and every pole."""
    if not qc.get("randomized_gates_and_obstacles", False):
        return EXACT, EXACT
    name = "gates_and_obstacles_randomization_info"
    key = f"quadrotor_config.{name}"
    if name not in qc:
        p.add(key, "missing required key (randomized_gates_and_obstacles is true)")
        return EXACT, EXACT
    info = check_keys(p, qc[name], key, {"gates", "obstacles"})
    out = []
    for kind in ("gates", "obstacles"):
        if kind not in info:
            out.append(EXACT)
            continue
        t = check_keys(p, info[kind], f"{key}.{kind}", {"distrib", "low", "high"})
        if t.get("distrib", "uniform") != "uniform":
            p.add(
                f"{key}.{kind}.distrib", f"only 'uniform' gives a bound, got {shown(t['distrib'])}"
            )
        side = {}
        for end in ("low", "high"):
            v = t.get(end, 0.0)
            if not _num(v):
                p.add(
                    f"{key}.{kind}.{end}",
                    f"expected a finite number within +-{LIMIT:g}, got {shown(v)}",
                )
                v = 0.0
            side[end] = float(v)
        if side["low"] > side["high"]:
            p.add(f"{key}.{kind}", f"low {side['low']} must not exceed high {side['high']}")
            side = {"low": 0.0, "high": 0.0}
        lo, hi = side["low"], side["high"]
        # x, y and (the third draw) yaw; a pole's yaw turns a cylinder into itself
        yaw_lo, yaw_hi = (lo, hi) if kind == "gates" else (0.0, 0.0)
        out.append(PoseBounds((lo, lo, 0.0, yaw_lo), (hi, hi, 0.0, yaw_hi)))
    return out[0], out[1]


def _distrib(p: Problems, t, key: str) -> tuple[float, float] | None:
    """(low, high) of one `{distrib: uniform, low, high}` entry, or None (reported)."""
    t = check_keys(p, t, key, {"distrib", "low", "high"})
    if t.get("distrib", "uniform") != "uniform":
        p.warn(f"{key}.distrib", f"{shown(t.get('distrib'))} is not modelled (not drawn)")
        return None
    vals = []
    for end in ("low", "high"):
        v = t.get(end, 0.0)
        if not _num(v):
            p.add(f"{key}.{end}", f"expected a finite number within +-{LIMIT:g}, got {shown(v)}")
            return None
        vals.append(float(v))
    if vals[0] > vals[1]:
        p.add(key, f"low {vals[0]} must not exceed high {vals[1]}")
        return None
    return vals[0], vals[1]


START_KEYS = {"init_x": 0, "init_y": 1, "init_z": 2, "init_psi": 3, "init_phi": 4, "init_theta": 5}
INERTIA_KEYS = ("Ixx", "Iyy", "Izz")


def _start_bounds(p: Problems, qc: dict) -> PoseBounds:
    """The start pose's offsets (x, y, z, yaw, roll, pitch) when `randomized_init` is on."""
    name = "init_state_randomization_info"
    if not qc.get("randomized_init", False) or name not in qc:
        return EXACT
    key = f"quadrotor_config.{name}"
    info = check_keys(p, qc[name], key, INIT_KEYS)
    lo, hi = [0.0] * 6, [0.0] * 6
    for k, t in info.items():
        b = _distrib(p, t, f"{key}.{k}")
        if b is None:
            continue
        if k not in START_KEYS:
            if b != (0.0, 0.0):
                p.warn(f"{key}.{k}", "offsets on the start's velocities are not modelled")
            continue
        lo[START_KEYS[k]], hi[START_KEYS[k]] = b
    return PoseBounds(tuple(lo), tuple(hi))


def _vehicle(p: Problems, qc: dict) -> VehicleBounds:
    """Mass and inertia offsets (with `randomized_inertial_prop`) and the disturbances."""
    mass, inertia = (0.0, 0.0), ZERO3
    name = "inertial_prop_randomization_info"
    if qc.get("randomized_inertial_prop", False) and name in qc:
        key = f"quadrotor_config.{name}"
        info = check_keys(p, qc[name], key, {"M", *INERTIA_KEYS})
        lo, hi = [0.0] * 3, [0.0] * 3
        for k, t in info.items():
            b = _distrib(p, t, f"{key}.{k}")
            if b is None:
                continue
            if k == "M":
                mass = b
            else:
                i = INERTIA_KEYS.index(k)
                lo[i], hi[i] = b
        inertia = (tuple(lo), tuple(hi))
    noise, force = 0.0, ZERO3
    d = qc.get("disturbances", {})
    key = "quadrotor_config.disturbances"
    if not isinstance(d, dict):
        p.add(key, f"expected a mapping, got {shown(d)}")
        d = {}
    for mode, specs in d.items():
        where = f"{key}.{mode}"
        if not isinstance(specs, list):
            p.add(where, f"expected a list of disturbances, got {shown(specs)}")
            continue
        for i, spec in enumerate(specs):
            at = f"{where}[{i}]"
            if not isinstance(spec, dict):
                p.add(at, f"expected a mapping, got {shown(spec)}")
                continue
            fn = spec.get("disturbance_func")
            if mode == "action" and fn == "white_noise":
                check_keys(p, spec, at, {"disturbance_func", "std"})
                std = spec.get("std", 1.0)
                if not _num(std) or std < 0:
                    p.add(f"{at}.std", f"expected a number >= 0, got {shown(std)}")
                else:
                    noise = float(std)
            elif mode == "dynamics" and fn == "uniform":
                check_keys(p, spec, at, {"disturbance_func", "low", "high"})
                lo = _row(p, spec.get("low"), f"{at}.low", 3)
                hi = _row(p, spec.get("high"), f"{at}.high", 3)
                if lo is not None and hi is not None:
                    if any(a > b for a, b in zip(lo, hi, strict=True)):
                        p.add(at, f"low {lo} must not exceed high {hi}")
                    else:
                        force = (tuple(lo), tuple(hi))
            else:
                p.warn(at, f"disturbance {shown(fn)} on {shown(mode)} is not modelled")
    return VehicleBounds(mass, inertia, noise, "thrust" if noise else "setpoint", force)


def read_scg(path: str, data: dict | None = None) -> Track:
    """Read a safe-control-gym YAML file (or its already parsed `data`)."""
    data = parse_yaml(path) if data is None else data
    p = Problems(path)
    check_keys(p, data, "", TOP_KEYS)
    name = string(p, data, "name", "", default=Path(path).stem[:MAX_NAME], max_len=MAX_NAME)
    description = string(p, data, "description", "", default="safe-control-gym competition YAML")
    if "quadrotor_config" not in data:
        p.add("quadrotor_config", "missing required table")
        p.raise_if_any()
    qc = check_keys(p, data["quadrotor_config"], "quadrotor_config", TRACK_KEYS | SIM_KEYS)

    gates: list[Gate] = []
    rows = qc.get("gates")
    if rows is None:
        p.add("quadrotor_config.gates", "missing required key")
        rows = []
    elif not isinstance(rows, list) or not rows:
        p.add(
            "quadrotor_config.gates", f"expected a non-empty list of gate rows, got {shown(rows)}"
        )
        rows = []
    for i, raw in enumerate(rows):
        key = f"quadrotor_config.gates[{i}]"
        row = _row(p, raw, key, 7)
        if row is None:
            continue
        x, y, z, roll, pitch, psi, t = row
        if t not in GATE_TYPES:
            p.add(f"{key}[6]", f"unknown gate type {shown(raw[6])} (0 = tall, 1 = low)")
            continue
        if roll != 0.0 or pitch != 0.0:
            p.add(key, f"tilted gates are not supported (roll {roll}, pitch {pitch})")
            continue
        tname = GATE_TYPES[int(t)]
        kind = PREDEFINED_GATE_TYPES[tname]
        gates.append(Gate(i + 1, (x, y, z + kind.center_height), psi + math.pi / 2, tname, kind))

    obstacles: list[Obstacle] = []
    rows = qc.get("obstacles", [])
    if not isinstance(rows, list):
        p.add("quadrotor_config.obstacles", f"expected a list of obstacle rows, got {shown(rows)}")
        rows = []
    for i, raw in enumerate(rows):
        key = f"quadrotor_config.obstacles[{i}]"
        row = _row(p, raw, key, 6)
        if row is None:
            continue
        if row[2] != 0.0:
            p.add(f"{key}[2]", f"poles stand on the ground: z must be 0, got {row[2]}")
            continue
        obstacles.append(Obstacle((row[0], row[1]), SCG_POLE_RADIUS, SCG_POLE_HEIGHT))

    start, start_yaw = None, 0.0
    init = qc.get("init_state")
    if init is None:
        p.add("quadrotor_config.init_state", "missing required key")
    else:
        init = check_keys(p, init, "quadrotor_config.init_state", INIT_KEYS)
        vals = {}
        for k in ("init_x", "init_y", "init_z", "init_psi"):
            v = init.get(k, 0.0 if k == "init_psi" else None)
            if v is None:
                p.add(f"quadrotor_config.init_state.{k}", "missing required key")
            elif not _num(v):
                p.add(
                    f"quadrotor_config.init_state.{k}",
                    f"expected a finite number within +-{LIMIT:g}, got {shown(v)}",
                )
            else:
                vals[k] = float(v)
        if len(vals) == 4:
            start = (vals["init_x"], vals["init_y"], vals["init_z"])
            start_yaw = vals["init_psi"]

    goal = None
    if "task_info" in qc:
        ti = qc["task_info"]
        if not isinstance(ti, dict):
            p.add("quadrotor_config.task_info", f"expected a mapping, got {shown(ti)}")
        elif "stabilization_goal" in ti:
            key = "quadrotor_config.task_info.stabilization_goal"
            g = _row(p, ti["stabilization_goal"], key, 3)
            goal = tuple(g) if g else None

    arena = None
    if "constraints" not in qc:
        p.add("quadrotor_config.constraints", "missing required key (the arena)")
    else:
        arena = _arena(p, qc["constraints"])
    gate_b, pole_b = _uncertainty(p, qc)
    if qc.get("adversary_disturbance"):
        p.warn("quadrotor_config.adversary_disturbance", "not modelled (no adversary is flown)")
    reseed = qc.get("reseed_on_reset", False)
    if not isinstance(reseed, bool):
        p.add("quadrotor_config.reseed_on_reset", f"expected true or false, got {shown(reseed)}")
    uncertainty = Uncertainty(
        (gate_b,) * len(gates),
        (pole_b,) * len(obstacles),
        start=_start_bounds(p, qc),
        vehicle=_vehicle(p, qc),
        per_trial=reseed is not True,
    )

    return covered_track(
        p,
        Margins(),
        name=name,
        description=description,
        arena=arena,
        start_pos=start,
        start_yaw=start_yaw,
        goal=goal,
        gates=tuple(gates),
        obstacles=tuple(obstacles),
        order=tuple(g.id for g in gates),
        source=path,
        uncertainty=uncertainty,
    )
