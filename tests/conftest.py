"""Fixtures many test modules share: the embedded default track and its World (per module)."""

from __future__ import annotations

import pytest

from collision.track import Track
from collision.world import World
from experiments.tracks import default_track_path, load_track


@pytest.fixture(scope="module")
def track() -> Track:
    return load_track(default_track_path())


@pytest.fixture(scope="module")
def world(track: Track) -> World:
    return World.from_track(track)
