"""`load_track(path_or_name)`: a track file, or a shipped track by name, parsed and validated."""

from __future__ import annotations

from pathlib import Path

from collision.track import Track
from planners.gates import DEFAULT_APPROACH


def track_path(path_or_name: str | Path) -> str:
    """The file of `path_or_name`: itself when it exists, else the shipped track of that name
    (`"forest"`, `"forest.toml"`)."""
    from experiments.tracks import default_track_path

    text = str(path_or_name)
    if Path(text).exists() or "/" in text or "\\" in text:
        return text
    folder = Path(default_track_path()).parent
    for candidate in (folder / text, folder / f"{text}.toml"):
        if candidate.is_file():
            return str(candidate)
    return text  # the reader says "no such file"


def load_track(path_or_name: str | Path, approach: float = DEFAULT_APPROACH) -> Track:
    """The track, validated (a `TrackError` listing every problem otherwise)."""
    from experiments.validate import load_valid_track

    return load_valid_track(track_path(path_or_name), approach)
