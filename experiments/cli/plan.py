"""`gateplan plan TRACK`: plan every gate leg with one planner and write the race path as JSON.

Exit 0 when every leg is solved, 3 when any is not (the JSON is still written, unsolved legs
marked), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

from experiments.cli.options import add_plan_arguments, settings_from
from experiments.cli.progress import PlanProgress, add_progress_argument, wanted

HELP = "plan a race path through the gates"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "track",
        nargs="?",
        default=None,
        help="track file or shipped track name (default: the embedded AER1217 course)",
    )
    add_plan_arguments(parser)
    add_progress_argument(parser)
    parser.add_argument(
        "--out",
        default=None,
        metavar="PLAN.json",
        help="write the plan JSON here (default: stdout)",
    )
    parser.add_argument(
        "--plot",
        default=None,
        metavar="PLAN.png",
        help="draw the track, path (and tree) top view and 3D",
    )
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace an existing --out / --plot file (otherwise refused)",
    )
    parser.add_argument("--plot-tree", action="store_true", help="draw the planner's tree too")


def run(args: argparse.Namespace) -> int:
    from experiments.outputs import check_file_out, write_json
    from experiments.tracks import default_track_path, load_track
    from planners.race import plan_with

    settings = settings_from(args, flight=False).plan
    track = load_track(args.track or default_track_path(), settings.approach)
    for flag, out in (("--out", args.out), ("--plot", args.plot)):
        if out:  # before any planning: refused now, not after the plan
            check_file_out(out, args.force, flag)
    from planners.legs import race_legs

    legs = len(race_legs(track, settings.approach))
    with PlanProgress(wanted(args), legs, settings.time_limit):
        plan = plan_with(track, settings)
    if args.out:
        write_json(args.out, plan.to_dict(), indent=1, label=f"--out {args.out}")
    else:
        print(json.dumps(plan.to_dict(), indent=1), flush=True)
    if args.plot:
        from experiments.plots.track import plot_plan

        plot_plan(plan, args.plot, tree=args.plot_tree)
    solved = sum(r.solved for r in plan.results)
    summary = f"{track.name}: {plan.planner}, {solved}/{len(plan.results)} legs solved" + (
        f", length {plan.length:.3f} m" if plan.solved else f" ({plan.failure})"
    )
    print(summary, file=sys.stderr if not args.out else sys.stdout)
    return 0 if plan.solved else 3
