"""Track files and their readers. `load_track` is the one entry: it takes a file in any
supported format or a shipped track's name, picks the reader from the file's form, and
validates the result. The format is specified in TRACK_FORMAT.md beside this module."""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

from collision.gates import DEFAULT_APPROACH
from collision.track import Track
from experiments.tracks.errors import Problems, TrackError
from experiments.tracks.native import parse_toml, read_native

DEFAULT_TRACK = "aer1217.toml"

__all__ = [
    "TrackError",
    "load_track",
    "parse_track",
    "resolve_track",
    "shipped_names",
    "default_track_path",
    "shipped_tracks",
    "foreign_tracks",
    "is_lsy",
]


def default_track_path() -> str:
    """The embedded default track (the AER1217 course layout), shipped inside the package."""
    return str(resources.files("experiments.tracks").joinpath(DEFAULT_TRACK))


def is_lsy(data: dict) -> bool:
    """An lsy_drone_racing level file: its track lives under `[env]`, ours at the top level."""
    return "env" in data


def _folder() -> Path:
    return Path(default_track_path()).parent


def shipped_tracks() -> list[str]:
    """Every native track file shipped with the package (lsy-format .toml files excluded)."""
    return sorted(str(p) for p in _folder().glob("*.toml") if not is_lsy(parse_toml(str(p))))


def foreign_tracks() -> list[str]:
    """Shipped tracks in the foreign formats (safe-control-gym YAML, lsy TOML): native twins'
    counterparts, for the readers' tests."""
    yaml_files = [*_folder().glob("*.yaml"), *_folder().glob("*.yml")]
    lsy_files = [p for p in _folder().glob("*.toml") if is_lsy(parse_toml(str(p)))]
    return sorted(str(p) for p in yaml_files + lsy_files)


def shipped_names() -> dict[str, str]:
    """Shipped track files by name (file stem): what `load_track("forest")` finds. A name with
    both a native .toml and a foreign twin means the native file."""
    files = sorted(_folder().glob("*.toml")) + sorted(
        [*_folder().glob("*.yaml"), *_folder().glob("*.yml")]
    )
    names: dict[str, str] = {}
    for f in files:
        names.setdefault(f.stem, str(f))
    return dict(sorted(names.items()))


def is_track_name(text: str) -> bool:
    """A bare name (no folder, no suffix) that is not an existing file: a shipped track's name."""
    return not ("/" in text or "\\" in text or Path(text).suffix or Path(text).exists())


def resolve_track(path_or_name: str | Path) -> str:
    """The file a track argument means: the path itself, or the shipped file of that name."""
    text = str(path_or_name)
    if not is_track_name(text):
        return text
    names = shipped_names()
    if text not in names:
        raise TrackError(
            f"{text}: no such file, and no shipped track of that name (shipped: {', '.join(names)})"
        )
    return names[text]


def parse_track(path: str | Path) -> Track:
    """Read a track in any supported format (native TOML, safe-control-gym YAML, lsy TOML)
    without the geometric checks: what `validate_track` works on. Use `load_track`."""
    path = str(path)
    p = Problems(path)
    suffix = Path(path).suffix.lower()
    if suffix not in (".toml", ".yaml", ".yml") and Path(path).is_file():
        p.add(
            "", f"unknown track format {suffix or '(no suffix)'!r} (expected .toml, .yaml or .yml)"
        )
    p.raise_if_any()
    if suffix in (".yaml", ".yml"):
        from experiments.tracks.scg import read_scg

        return read_scg(path)
    data = parse_toml(path)
    if is_lsy(data):
        from experiments.tracks.lsy import read_lsy

        return read_lsy(path, data)
    return read_native(path, data)


def load_track(path_or_name: str | Path, approach: float = DEFAULT_APPROACH) -> Track:
    """The track of a file (any supported format) or a shipped track's name (`"forest"`),
    parsed and validated; `TrackError` with every problem otherwise.

    Every command that plans or flies starts here, so a track that `gateplan validate` rejects
    is never planned on. `approach` is the distance of the approach points checked at each gate.
    """
    from experiments.tracks.validate import validate_track

    track = parse_track(resolve_track(path_or_name))
    problems = validate_track(track, approach)
    if problems:
        raise TrackError(problems)
    for line in track.warnings:  # declared, not modelled: said once per load, never silent
        print(f"warning: {line}", file=sys.stderr, flush=True)
    return track
