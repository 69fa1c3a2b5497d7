"""The planning and flight flags of `plan`, `fly` and `race`, and the one way they become
settings: `--config` file first, flags on top, all through `experiments.settings`."""

from __future__ import annotations

import argparse

from experiments.flight.settings import FlightSettings
from experiments.settings import (
    PlanOptions,
    PlanSettings,
    RaceSettings,
    RunConfig,
    TrajectorySettings,
    read_run_config,
    validate,
)
from planners.settings import DEFAULT_PLANNER

PLAN_FLAGS = {
    "seed": "--seed",
    "iterations": "--iterations",
    "time_limit": "--time-limit",
    "approach": "--approach",
    "dims": "--dims",
    "simplify": "--simplify",
}
FLIGHT_FLAGS = {
    "method": "--trajectory",
    "v_max": "--v-max",
    "a_max": "--a-max",
    "scaling": "--scaling",
    "gain": "--gain",
    "sim": "--sim",
    "refine": "--refine",
    "jerk_max": "--jerk-max",
    "hover_s": "--hover",
    "ctrl_freq": "--ctrl-freq",
    "pyb_freq": "--pyb-freq",
    "gui": "--gui",
    "video": "--video",
    "latency": "--latency",
}


def latency_arg(text: str) -> str | float:
    """`--latency measured|SECONDS`: the word, or a number (checked by FlightSettings)."""
    if text == "measured":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected 'measured' or a number of seconds, got {text!r}"
        ) from None


def _help(model, key: str, text: str = "") -> str:
    f = model.model_fields[key]
    default = "" if f.default is None else f" (default {f.default})"
    return (text or f.description or key) + default


def add_plan_arguments(parser: argparse.ArgumentParser) -> None:
    """--planner, --seed, budgets, --approach, --dims, --simplify, --config."""
    parser.add_argument(
        "--planner",
        metavar="NAME",
        help=f"planner (default {DEFAULT_PLANNER}; see `gateplan planners`)",
    )
    parser.add_argument(
        "--seed",
        type=int,
        metavar="N",
        help=_help(PlanOptions, "seed", "random seed, 0 <= N < 2**63"),
    )
    parser.add_argument(
        "--iterations",
        type=int,
        metavar="K",
        help="iteration budget per leg (reproducible); with neither budget "
        "the planner's own stopping rule",
    )
    parser.add_argument("--time-limit", type=float, metavar="S", help="wall-time budget per leg")
    parser.add_argument(
        "--approach",
        type=float,
        metavar="M",
        help=_help(PlanOptions, "approach", "approach-point distance from each gate centre, m"),
    )
    parser.add_argument(
        "--dims", type=int, metavar="2|3", help="plan in 3D (default) or in 2D at each leg's height"
    )
    parser.add_argument(
        "--simplify",
        action="store_true",
        default=None,
        help="shorten each leg's path (OMPL PathSimplifier / our shortcut)",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="TOML with [planner] name + parameters, [plan] defaults, [flight] "
        "settings (flags win)",
    )


def add_flight_arguments(parser: argparse.ArgumentParser) -> None:
    """Trajectory limits and flight settings of `fly` and `race`."""
    parser.add_argument(
        "--trajectory",
        dest="method",
        metavar="METHOD",
        help=_help(
            TrajectorySettings,
            "method",
            "spline (the verified spline, time-scaled) or time-optimal (the racing "
            "line: the compiled minimum-time line through the gates, verified; falls "
            "back to the spline and says so)",
        ),
    )
    parser.add_argument("--v-max", type=float, metavar="V", help=_help(TrajectorySettings, "v_max"))
    parser.add_argument("--a-max", type=float, metavar="A", help=_help(TrajectorySettings, "a_max"))
    parser.add_argument(
        "--scaling",
        help=_help(
            TrajectorySettings,
            "scaling",
            "optimal (time-optimal under the limits) or gain (the seed's fixed gain)",
        ),
    )
    parser.add_argument("--gain", type=float, help=_help(TrajectorySettings, "gain"))
    parser.add_argument(
        "--sim",
        metavar="NAME",
        help="simulator: pybullet (default) or crazyflow (lsy_drone_racing's: cf21B_500, "
        "first_principles at 500 Hz, state commands at 50 Hz; pip install 'gateplan[crazyflow]')",
    )
    parser.add_argument(
        "--refine", action="store_true", default=None, help=_help(TrajectorySettings, "refine")
    )
    parser.add_argument(
        "--jerk-max", type=float, metavar="J", help=_help(TrajectorySettings, "jerk_max")
    )
    parser.add_argument(
        "--hover", type=float, metavar="S", dest="hover_s", help=_help(FlightSettings, "hover_s")
    )
    parser.add_argument(
        "--ctrl-freq", type=int, metavar="HZ", help=_help(FlightSettings, "ctrl_freq")
    )
    parser.add_argument(
        "--pyb-freq", type=int, metavar="HZ", help=_help(FlightSettings, "pyb_freq")
    )
    parser.add_argument("--gui", action="store_true", default=None, help="show the PyBullet window")
    parser.add_argument("--video", metavar="FILE", help="save the flight as .gif or .mp4")
    parser.add_argument(
        "--latency",
        type=latency_arg,
        metavar="measured|SECONDS",
        help="how long each in-flight replan takes: measured (its real wall time, the "
        "default) or SECONDS (exactly that long in simulated time: a (seed, trial) flies "
        "the same on any machine)",
    )
    parser.add_argument(
        "--uncertainty",
        choices=("inflate", "nominal", "replan"),
        help="how the race meets uncertain gates and poles: inflate (plan on "
        "the inflated world, default), nominal (plan on the nominal world, fly "
        "blind), replan (replan when an object seen in range has moved)",
    )
    parser.add_argument(
        "--trial",
        type=int,
        metavar="K",
        help="fly the K-th true track drawn for the seed (default: the nominal track is the truth)",
    )


def _given(args: argparse.Namespace, flags: dict[str, str]) -> dict:
    return {k: getattr(args, k) for k in flags if getattr(args, k, None) is not None}


def settings_from(args: argparse.Namespace, flight: bool = True) -> RaceSettings:
    """The run's settings: the config file's, then the flags'; every value checked, and the
    planner and its parameters too, before any track is read."""
    from planners.registry import get_planner, resolve_params

    config = read_run_config(args.config) if args.config else RunConfig()
    source = args.config or ""
    flags = validate(PlanOptions, _given(args, PLAN_FLAGS), "", names=PLAN_FLAGS)
    planner = args.planner or config.planner.name or DEFAULT_PLANNER
    own = config.planner.name in (None, planner)
    params = config.planner.params if own else {}  # a config's parameters are its planner's
    plan = validate(
        PlanSettings,
        {
            **config.plan.model_dump(exclude_unset=True),
            **flags.model_dump(exclude_unset=True),
            "planner": planner,
            "params": params,
        },
        source,
    )
    resolve_params(get_planner(planner), params, source, "planner")
    if not flight:
        return RaceSettings(plan=plan)
    given = _given(args, FLIGHT_FLAGS)
    validate(FlightSettings, given, "", names=FLIGHT_FLAGS)
    fl = validate(
        FlightSettings,
        {**config.flight.model_dump(exclude_unset=True), **given},
        source or "flight settings",
        "flight.",
    )
    extra = {
        k: getattr(args, k) for k in ("uncertainty", "trial") if getattr(args, k, None) is not None
    }
    validate(RaceSettings, extra, "", names={"uncertainty": "--uncertainty", "trial": "--trial"})
    return RaceSettings(plan=plan, flight=fl, **extra)
