"""`gateplan fly TRACK`: plan the race, build the verified trajectory, fly it in PyBullet.

Exit 0 when the flight succeeds (every gate in order, no collision, landed), 3 when a leg could
not be planned, 4 when the trajectory cannot be made free or the flight fails. The argument
helpers here are shared with `gateplan race`.
"""

from __future__ import annotations

import argparse
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from experiments.errors import UserError

HELP = "plan, build the trajectory and fly it in PyBullet"
DEFAULT_PLANNER = "biased-rrtstar"
DEFAULT_ITERATIONS = 2000
CONFIG_TABLES = {"planner", "plan", "flight"}
# [planner] and [plan] as `gateplan plan --config` reads them (experiments/config.py)
PLAN_KEYS = {"seed": (int,), "iterations": (int,), "time_limit": (int, float),
             "approach": (int, float), "dims": (int,), "simplify": (bool,)}
EXIT_UNSOLVED = 3
EXIT_FLIGHT_FAILED = 4


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", help="track file (native TOML, safe-control-gym YAML, lsy TOML)")
    add_common_arguments(parser)
    parser.add_argument("--json", metavar="OUT", help="write the flight summary as JSON")
    parser.add_argument("--states", metavar="FILE", help="write the flown states as CSV")


def add_common_arguments(parser: argparse.ArgumentParser) -> None:
    """Planning and flight options shared by `fly` and `race`."""
    parser.add_argument("--planner", metavar="NAME", help=f"planner (default {DEFAULT_PLANNER})")
    parser.add_argument("--seed", type=int, help="random seed (default 0)")
    parser.add_argument("--iterations", type=int, metavar="K",
                        help=f"iteration budget per leg (default {DEFAULT_ITERATIONS})")
    parser.add_argument("--time-limit", type=float, metavar="S", help="wall-time budget per leg")
    from experiments.flight import FlightSettings

    d = FlightSettings()
    parser.add_argument("--v-max", type=float, metavar="V",
                        help=f"speed limit, m/s (default {d.v_max:g})")
    parser.add_argument("--a-max", type=float, metavar="A",
                        help=f"acceleration limit incl. centripetal, m/s^2 (default {d.a_max:g})")
    parser.add_argument("--scaling", choices=("optimal", "gain"),
                        help="time-scaling: time-optimal under the limits, or the seed's gain")
    parser.add_argument("--gain", type=float, help="path speed of --scaling gain, m/s")
    parser.add_argument("--ctrl-freq", type=int, metavar="HZ",
                        help=f"control (setpoint) rate (default {d.ctrl_freq})")
    parser.add_argument("--pyb-freq", type=int, metavar="HZ",
                        help=f"physics rate (default {d.pyb_freq})")
    parser.add_argument("--simplify", action="store_true",
                        help="shorten the planned path before the spline (off: raw planner path)")
    parser.add_argument("--config", metavar="FILE",
                        help="TOML with [planner] name + parameters, [plan] seed/iterations/"
                        "time_limit/approach, [flight] settings")
    parser.add_argument("--gui", action="store_true", help="show the PyBullet window")
    parser.add_argument("--video", metavar="FILE", help="save the flight as .gif or .mp4")
    parser.add_argument("--force", action="store_true",
                        help="replace existing outputs (otherwise an existing one is refused)")


def read_run_config(path: str) -> dict[str, Any]:
    """The optional config file, checked key by key: [planner], [plan], [flight]."""
    from experiments.flight import FlightSettings
    from experiments.tracks.errors import Problems
    from experiments.tracks.fields import check_keys
    from experiments.tracks.native import parse_toml

    p = Problems(path)
    data = parse_toml(path)
    check_keys(p, data, "", CONFIG_TABLES)
    out: dict[str, Any] = {"planner": None, "params": {}, "plan": {}, "flight": {}}
    planner = check_keys(p, data.get("planner", {}), "planner", set(data.get("planner", {})))
    if "name" in planner:
        if not isinstance(planner["name"], str):
            p.add("planner.name", f"expected a string, got {planner['name']!r}")
        else:
            out["planner"] = planner["name"]
    out["params"] = {k: v for k, v in planner.items() if k != "name"}
    if out["planner"] is not None:
        from planners.registry import get_planner, resolve_params

        try:
            resolve_params(get_planner(out["planner"]), out["params"])
        except UserError as e:
            p.add("planner", e.lines[0])
    elif out["params"]:
        p.add("planner.name", "missing (parameters need a planner name)")
    plan = check_keys(p, data.get("plan", {}), "plan", set(PLAN_KEYS))
    for key, value in plan.items():
        types = PLAN_KEYS.get(key)
        if types is None:
            continue
        if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
            p.add(f"plan.{key}", f"expected {types[-1].__name__}, got {value!r}")
        else:
            out["plan"][key] = value
    known = {f.name: f for f in fields(FlightSettings)}
    flight = check_keys(p, data.get("flight", {}), "flight", set(known) - {"gui", "video"})
    defaults = FlightSettings()
    for key, value in flight.items():
        if key not in known or key in ("gui", "video"):
            continue
        default = getattr(defaults, key)
        if isinstance(default, bool):
            ok = isinstance(value, bool)
        elif isinstance(default, int | float):
            ok = isinstance(value, int | float) and not isinstance(value, bool)
            if ok and isinstance(default, int) and not isinstance(value, int):
                ok = False
        else:
            ok = isinstance(value, str)
        if not ok:
            p.add(f"flight.{key}", f"expected {type(default).__name__}, got {value!r}")
        else:
            out["flight"][key] = value
    p.raise_if_any()
    return out


def run_options(args: argparse.Namespace):
    """(planner, params, seed, budget, plan options, FlightSettings) from config and flags."""
    from experiments.flight import FlightSettings
    from planners.problem import Budget

    cfg = read_run_config(args.config) if args.config else {
        "planner": None, "params": {}, "plan": {}, "flight": {}}
    planner = args.planner or cfg["planner"] or DEFAULT_PLANNER
    if args.planner and cfg["planner"] and args.planner != cfg["planner"]:
        params = {}  # the config's parameters belong to its own planner
    else:
        params = cfg["params"]
    plan = cfg["plan"]
    seed = args.seed if args.seed is not None else int(plan.get("seed", 0))
    iterations = args.iterations if args.iterations is not None else plan.get("iterations")
    time_limit = args.time_limit if args.time_limit is not None else plan.get("time_limit")
    if iterations is None and time_limit is None:
        iterations = DEFAULT_ITERATIONS
    if iterations is not None and iterations < 1:
        raise UserError(f"--iterations must be >= 1, got {iterations}")
    if time_limit is not None and not time_limit > 0:
        raise UserError(f"--time-limit must be > 0, got {time_limit}")
    budget = Budget(iterations=iterations, time_limit=time_limit)
    settings = replace(FlightSettings(), **cfg["flight"])
    flags = {"v_max": args.v_max, "a_max": args.a_max, "scaling": args.scaling,
             "gain": args.gain, "ctrl_freq": args.ctrl_freq, "pyb_freq": args.pyb_freq,
             "video": args.video}
    settings = replace(settings, gui=bool(args.gui),
                       **{k: v for k, v in flags.items() if v is not None})
    for key in ("v_max", "a_max", "gain"):
        if not getattr(settings, key) > 0:
            raise UserError(f"--{key.replace('_', '-')} must be > 0, got {getattr(settings, key)}")
    settings.check()
    options = {"approach": float(plan.get("approach", 0.3)), "dims": int(plan.get("dims", 3)),
               "simplify": bool(getattr(args, "simplify", False) or plan.get("simplify", False))}
    return planner, params, seed, budget, options, settings


def plan_for(track, args: argparse.Namespace):
    """Plan the race as the flags say; returns (plan, world, settings)."""
    from collision.world import World
    from planners.race import plan_race

    planner, params, seed, budget, options, settings = run_options(args)
    world = World.from_track(track)
    plan = plan_race(track, planner, params, seed, budget, world=world, **options)
    return plan, world, settings


def write_json(path: str | Path, data: dict) -> None:
    from experiments.outputs import write_json as write

    write(path, data, indent=2)


def write_states(path: str | Path, result) -> None:
    from experiments.outputs import write_table

    write_table(result.states, path, float_format="%.6g")


def check_outputs(args: argparse.Namespace, flags: dict[str, str | None]) -> None:
    """Before any work: every file output can be written and replaces nothing unless --force."""
    from experiments.outputs import check_file_out

    for flag, path in flags.items():
        if path:
            check_file_out(path, args.force, flag)


def landed_text(result) -> str:
    if result.landed:
        return "yes"
    return "no (crashed)" if result.crashed else "no"


def summary_lines(result) -> list[str]:
    d = result
    lap = f"{d.lap_time_s:.2f} s" if d.lap_time_s is not None else "-"
    crashes = ", ".join(f"{c['body']} at {c['time_s']:.2f} s" for c in d.collisions) or "none"
    return [
        f"  success          {'yes' if d.success else 'NO: ' + d.failure}",
        f"  gates passed     {d.gates_passed} of {d.order}",
        f"  lap time         {lap}  (planned {d.planned_lap_s:.2f} s, trajectory "
        f"{d.planned_duration_s:.2f} s)",
        f"  tracking error   max {d.max_tracking_error_m:.3f} m, mean "
        f"{d.mean_tracking_error_m:.3f} m",
        f"  clearance        planned {d.min_clearance_m:.3f} m (inflated parts), "
        f"flown {d.flown_clearance_m:.3f} m (real parts)",
        f"  collisions       {crashes}",
        f"  landed           {landed_text(d)}  (flight {d.flight_time_s:.2f} s)",
    ]


def run(args: argparse.Namespace) -> int:
    from experiments.flight import flight_to_dict, fly_plan
    from experiments.validate import load_valid_track

    check_outputs(args, {"--json": args.json, "--states": args.states, "--video": args.video})
    track = load_valid_track(args.track)
    plan, world, settings = plan_for(track, args)
    if not plan.solved:
        raise UserError(f"{args.track}: planning failed: {plan.failure}", EXIT_UNSOLVED)
    result = fly_plan(plan, world, settings)
    if args.json:
        write_json(args.json, flight_to_dict(result))
    if args.states:
        write_states(args.states, result)
    print(f"{track.name}: {plan.planner}, seed {plan.seed}, v_max {settings.v_max:g} m/s, "
          f"a_max {settings.a_max:g} m/s^2, {settings.scaling} scaling")
    print("\n".join(summary_lines(result)))
    return 0 if result.success else EXIT_FLIGHT_FAILED
