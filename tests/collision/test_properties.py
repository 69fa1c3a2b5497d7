"""Property tests: hypothesis searches near every part for a case where the checkers part ways.

Endpoints are drawn in a part's own frame, often snapped onto a face, edge or corner (or just off
it), which is where a wrong branch would show; hypothesis shrinks any failure to a small case.
Deterministic: derandomized, no example database.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from collision import World
from collision.fcl_backend import FclWorld
from collision.parts import BoxPart
from experiments.tracks import default_track_path, load_track

EPS = 1e-5
TRACK = load_track(default_track_path())
WORLD = World.from_track(TRACK)
GROWN = World.from_track(TRACK, grow=EPS)
SHRUNK = World.from_track(TRACK, grow=-EPS)
FCL = FclWorld.from_track(TRACK)

SNAPS = [0.0, 1e-9, -1e-9, 1e-6, -1e-6, 1e-4, -1e-4]
unit = st.floats(-1.6, 1.6, allow_nan=False)


@st.composite
def local_point(draw):
    """A point in [-1.6, 1.6]^3 of a part's half extents, some coordinates on the surface."""
    q = [draw(unit) for _ in range(3)]
    for k in range(3):
        if draw(st.booleans()):
            q[k] = draw(st.sampled_from([-1.0, 1.0])) * (1.0 + draw(st.sampled_from(SNAPS)))
    return q


def to_world(part, q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if isinstance(part, BoxPart):
        return part.center + (q * part.half) @ part.axes
    # cylinder: q[0] is the radius fraction, q[1] the angle, q[2] the height fraction
    r = abs(q[0]) * part.radius
    phi = q[1] * np.pi
    mid, half_h = 0.5 * (part.z_low + part.z_high), 0.5 * (part.z_high - part.z_low)
    return np.array(
        [part.xy[0] + r * np.cos(phi), part.xy[1] + r * np.sin(phi), mid + q[2] * half_h]
    )


segments = st.tuples(
    st.integers(0, len(WORLD.parts) - 1), local_point(), local_point(), st.booleans()
)


@settings(
    max_examples=1000,
    derandomize=True,
    database=None,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
@given(segments)
def test_fcl_within_the_band_and_scalar_equals_batch(case) -> None:
    k, a, b, same_part = case
    part = WORLD.parts[k]
    p0 = to_world(part, a)
    # the second endpoint near the same part, or near the next one (segments between parts)
    p1 = to_world(part if same_part else WORLD.parts[(k + 1) % len(WORLD.parts)], b)
    p0a, p1a = p0[None, :], p1[None, :]
    lo = bool(SHRUNK.segments_collide(p0a, p1a)[0])
    hi = bool(GROWN.segments_collide(p0a, p1a)[0])
    fcl_ans = FCL.segment_collides(p0, p1)
    assert (not lo or fcl_ans) and (not fcl_ans or hi), (p0.tolist(), p1.tolist())
    if lo == hi:
        assert fcl_ans == lo
    batch = bool(WORLD.segments_collide(p0a, p1a)[0])
    assert WORLD.segment_collides(p0.tolist(), p1.tolist()) == batch
    assert (not lo or batch) and (not batch or hi)
