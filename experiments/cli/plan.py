"""`gateplan plan TRACK`: plan every gate leg with one planner and write the race path as JSON.

Exit 0 when every leg is solved, 3 when any is not (the JSON is still written, unsolved legs
marked), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

HELP = "plan a race path through the gates"

DEFAULT_ITERATIONS = 2000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", nargs="?", default=None,
                        help="track file (default: the embedded AER1217 course)")
    parser.add_argument("--planner", default=None, help="planner name (see `gateplan planners`)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    parser.add_argument("--time-limit", type=float, default=None, metavar="S",
                        help="wall-time budget per leg in seconds")
    parser.add_argument("--iterations", type=int, default=None, metavar="K",
                        help=f"iteration budget per leg (default {DEFAULT_ITERATIONS} when no "
                             "time limit is given)")
    parser.add_argument("--config", default=None, metavar="FILE",
                        help="TOML with [planner] name and parameters, [plan] defaults")
    parser.add_argument("--out", default=None, metavar="PLAN.json",
                        help="write the plan JSON here (default: stdout)")
    parser.add_argument("--plot", default=None, metavar="PLAN.png",
                        help="draw the track, path (and tree) top view and 3D")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing --out / --plot file (otherwise refused)")
    parser.add_argument("--plot-tree", action="store_true", help="draw the planner's tree too")
    parser.add_argument("--simplify", action="store_true", default=None,
                        help="shorten each leg's path (OMPL PathSimplifier / our shortcut)")
    parser.add_argument("--approach", type=float, default=None, metavar="M",
                        help="approach point distance from each gate centre (default 0.3 m)")
    parser.add_argument("--dims", type=int, choices=(2, 3), default=None,
                        help="plan in 3D (default) or in 2D at each leg's height")


def _pick(flag, config: dict, key: str, default):
    if flag is not None:
        return flag
    return config.get(key, default)


def run(args: argparse.Namespace) -> int:
    from experiments.config import PlannerConfig, read_config
    from experiments.errors import UserError
    from experiments.outputs import check_file_out, write_text
    from experiments.tracks import default_track_path
    from experiments.validate import load_valid_track
    from planners.problem import Budget
    from planners.race import plan_race, plan_to_dict
    from planners.registry import get_planner

    cfg = read_config(args.config) if args.config else PlannerConfig()
    name = args.planner or cfg.name or "biased-rrtstar"
    get_planner(name)  # an unknown name fails before any work
    params = cfg.params if (cfg.name is None or cfg.name == name) else {}
    iterations = _pick(args.iterations, cfg.plan, "iterations", None)
    time_limit = _pick(args.time_limit, cfg.plan, "time_limit", None)
    if iterations is None and time_limit is None:
        iterations = DEFAULT_ITERATIONS
    if iterations is not None and iterations < 1:
        raise UserError("--iterations: must be >= 1")
    if time_limit is not None and not time_limit > 0:
        raise UserError("--time-limit: must be > 0")
    approach = float(_pick(args.approach, cfg.plan, "approach", 0.3))
    if not approach > 0:
        raise UserError("--approach: must be > 0")
    seed = int(_pick(args.seed, cfg.plan, "seed", 0))
    dims = int(_pick(args.dims, cfg.plan, "dims", 3))
    if dims not in (2, 3):
        raise UserError(f"{cfg.path}: plan.dims: must be 2 or 3")
    simplify = bool(_pick(args.simplify, cfg.plan, "simplify", False))

    from planners.registry import resolve_params

    resolve_params(get_planner(name), params, cfg.path)  # bad overrides fail before the track
    for flag, out in (("--out", args.out), ("--plot", args.plot)):
        if out:  # before any work: refused now, not after the plan
            check_file_out(out, args.force, flag)
    track = load_valid_track(args.track or default_track_path(), approach)
    plan = plan_race(track, name, params, seed, Budget(iterations, time_limit),
                     approach=approach, simplify=simplify, dims=dims)
    data = plan_to_dict(plan)
    text = json.dumps(data, indent=1)
    if args.out:
        write_text(args.out, text + "\n", f"--out {args.out}")
    else:
        print(text, flush=True)
    if args.plot:
        from experiments.plots.track import plot_plan

        plot_plan(plan, args.plot, tree=args.plot_tree)
    solved = sum(r.solved for r in plan.results)
    summary = (f"{track.name}: {name}, {solved}/{len(plan.results)} legs solved"
               + (f", length {plan.length:.3f} m" if plan.solved else f" ({plan.failure})"))
    print(summary, file=sys.stderr if not args.out else sys.stdout)
    return 0 if plan.solved else 3
