"""`gateplan validate TRACK [TRACK ...]`: load, check and summarise track files.

Prints each good track's summary; every problem of every bad file is one "file: key: message"
line on stderr, and the exit code is 2 when any file had a problem.
"""

from __future__ import annotations

import argparse

HELP = "check a track file and print its summary"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "tracks",
        nargs="*",
        metavar="TRACK",
        help="track file(s): native TOML, safe-control-gym YAML or lsy_drone_racing TOML, or "
        "shipped tracks' names, e.g. forest (default: the embedded AER1217 course track)",
    )
    parser.add_argument(
        "--quiet",
        "-q",
        action="store_true",
        help="print one line per good track instead of the summary",
    )


def run(args: argparse.Namespace) -> int:
    from experiments.tracks import TrackError, default_track_path, load_track
    from experiments.tracks.validate import policies_line, track_summary

    problems: list[str] = []
    for path in args.tracks or [default_track_path()]:
        try:
            track = load_track(path)
        except TrackError as e:
            problems.extend(e.problems)
            continue
        if args.quiet:
            print(f"{path}: ok ({track.name}, {len(track.gates)} gates)")
        else:
            print(track_summary(track))
            print(policies_line(track))
            print(f"  ok: {path} is valid")
    if problems:
        raise TrackError(problems)
    return 0
