"""`gateplan plan TRACK`: plan every gate leg with one planner and write the race path as JSON.

Exit 0 when every leg is solved, 3 when any is not (the JSON is still written, unsolved legs
marked), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import sys

from experiments.cli.options import add_plan_arguments, settings_from
from planners.errors import OutputError

HELP = "plan a race path through the gates"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", nargs="?", default=None,
                        help="track file or shipped track name (default: the embedded "
                        "AER1217 course)")
    add_plan_arguments(parser)
    parser.add_argument("--out", default=None, metavar="PLAN.json",
                        help="write the plan JSON here (default: stdout)")
    parser.add_argument("--plot", default=None, metavar="PLAN.png",
                        help="draw the track, path (and tree) top view and 3D")
    parser.add_argument("--plot-tree", action="store_true", help="draw the planner's tree too")


def run(args: argparse.Namespace) -> int:
    from experiments.loading import load_track
    from experiments.tracks import default_track_path
    from planners.race import plan_with

    settings = settings_from(args, flight=False).plan
    track = load_track(args.track or default_track_path(), settings.approach)
    plan = plan_with(track, settings)
    text = json.dumps(plan.to_dict(), indent=1)
    if args.out:
        try:
            with open(args.out, "w") as f:
                f.write(text + "\n")
        except OSError as e:
            raise OutputError(f"{args.out}: cannot write: {e.strerror}") from None
    else:
        print(text)
    if args.plot:
        from experiments.plots.track import plot_plan

        try:
            plot_plan(plan, args.plot, tree=args.plot_tree)
        except OSError as e:
            raise OutputError(f"{args.plot}: cannot write: {e.strerror}") from None
    solved = sum(r.solved for r in plan.results)
    summary = (f"{track.name}: {plan.planner}, {solved}/{len(plan.results)} legs solved"
               + (f", length {plan.length:.3f} m" if plan.solved else f" ({plan.failure})"))
    print(summary, file=sys.stderr if not args.out else sys.stdout)
    return 0 if plan.solved else 3
