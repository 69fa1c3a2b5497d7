"""`load_track(path_or_name)`: a track file, or a shipped track by name, parsed and validated.

The one validating entry lives with the readers (`experiments.tracks.load_track`); this module
keeps the public API's name (`experiments.load_track`)."""

from __future__ import annotations

from experiments.tracks import load_track, resolve_track

__all__ = ["load_track", "track_path"]


def track_path(path_or_name: str) -> str:
    """The file of `path_or_name`: itself, or the shipped track of that name (`"forest"`)."""
    return resolve_track(path_or_name)
