"""Track files and their readers; `load_track` picks the reader from the file's form."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from collision.track import Track
from experiments.tracks.errors import Problems, TrackError
from experiments.tracks.native import parse_toml, read_native

DEFAULT_TRACK = "aer1217.toml"

__all__ = [
    "TrackError", "load_track", "default_track_path", "shipped_tracks", "foreign_tracks",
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


def load_track(path: str | Path) -> Track:
    """Load a track in any supported format: native TOML, safe-control-gym YAML, lsy TOML."""
    path = str(path)
    p = Problems(path)
    target = Path(path)
    suffix = target.suffix.lower()
    if not target.exists():
        p.add("", "no such file")
    elif target.is_dir():
        p.add("", "is a directory, not a track file")
    elif suffix not in (".toml", ".yaml", ".yml"):
        p.add("", f"unknown track format {suffix or '(no suffix)'!r} (expected .toml, .yaml "
              "or .yml)")
    p.raise_if_any()
    if suffix in (".yaml", ".yml"):
        from experiments.tracks.scg import read_scg

        return read_scg(path)
    data = parse_toml(path)
    if is_lsy(data):
        from experiments.tracks.lsy import read_lsy

        return read_lsy(path, data)
    return read_native(path, data)
