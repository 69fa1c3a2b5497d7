"""Track files and their readers; `load_track` picks the reader from the file's form."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from collision.track import Track
from experiments.tracks.errors import Problems, TrackError
from experiments.tracks.native import parse_toml, read_native

DEFAULT_TRACK = "aer1217.toml"

__all__ = ["TrackError", "load_track", "default_track_path", "shipped_tracks"]


def default_track_path() -> str:
    """The embedded default track (the AER1217 course layout), shipped inside the package."""
    return str(resources.files("experiments.tracks").joinpath(DEFAULT_TRACK))


def shipped_tracks() -> list[str]:
    """Every native track file shipped with the package."""
    folder = Path(default_track_path()).parent
    return sorted(str(p) for p in folder.glob("*.toml"))


def load_track(path: str | Path) -> Track:
    """Load a track in any supported format: native TOML, safe-control-gym YAML, lsy TOML."""
    path = str(path)
    suffix = Path(path).suffix.lower()
    if suffix in (".yaml", ".yml"):
        from experiments.tracks.scg import read_scg

        return read_scg(path)
    if suffix == ".toml":
        data = parse_toml(path)
        if "env" in data:
            from experiments.tracks.lsy import read_lsy

            return read_lsy(path, data)
        return read_native(path, data)
    p = Problems(path)
    if not Path(path).exists():
        p.add("", "no such file")
    else:
        p.add("", f"unknown track format {suffix!r} (expected .toml, .yaml or .yml)")
    p.raise_if_any()
    raise AssertionError("unreachable")
