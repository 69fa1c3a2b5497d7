"""`load_track(path_or_name)`: kept as the settings layer's import path; the one validating
entry lives in `experiments.tracks` (files in any format, shipped tracks by name)."""

from __future__ import annotations

from experiments.tracks import load_track, resolve_track

__all__ = ["load_track", "track_path"]

track_path = resolve_track
