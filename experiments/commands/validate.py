"""`gateplan validate TRACK`: load, check and summarise a track ."""

from __future__ import annotations

import argparse

HELP = "check a track file and print its summary"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("track", help="track file (native TOML, safe-control-gym YAML, lsy TOML)")


def run(args: argparse.Namespace) -> int:
    from collision import World
    from experiments.tracks import load_track

    track = load_track(args.track)
    world = World.from_track(track)
    print(f"{track.name}: {len(track.gates)} gates, {len(world.parts)} parts after inflation")
    return 0
