"""The inflate policy's inflation covers its bounds (issue 19): for every object of every shipped
track and of the peers' own files, 10,000 true poses drawn within its bounds (and every corner of
the bound box) put each true part inside the nominal part grown by its cover alone (no safety
margin). The true parts are the model's own (`gate_parts` of the moved gate, checked on a few
poses against the vectorised rigid motion used for the 10,000)."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from collision.gates import gate_parts
from collision.parts import pole_part
from collision.shapes import BoxPart, CylinderPart
from collision.track import Margins, PoseBounds
from experiments.tracks import load_track, shipped_tracks

PEERS = Path(__file__).parent / "peer_files"
TRACKS = [*shipped_tracks(), *sorted(str(p) for p in PEERS.iterdir())]
N = 10_000
EPS = 1e-9


def _poses(b: PoseBounds, rng: np.random.Generator) -> np.ndarray:
    """(N + 64, 6) offsets x, y, z, yaw, roll, pitch: uniform draws and the box's corners."""
    lo, hi = np.asarray(b.low), np.asarray(b.high)
    corners = np.array(
        [
            [b if bit else a for bit, a, b in zip(c, lo, hi, strict=True)]
            for c in itertools.product((0, 1), repeat=6)
        ]
    )
    return np.vstack([rng.uniform(lo, hi, (N, 6)), corners])


def _frames(yaw, roll, pitch) -> np.ndarray:
    """(M, 3, 3) gate frames, rows u, n, w: columns y, x, z of Rz(yaw) Ry(pitch) Rx(roll)."""
    r = Rotation.from_euler("ZYX", np.stack([yaw, pitch, roll], axis=1)).as_matrix()
    return np.stack([r[:, :, 1], r[:, :, 0], r[:, :, 2]], axis=1)


def _corners(half: np.ndarray) -> np.ndarray:
    return np.array(list(itertools.product((-1, 1), repeat=3)), dtype=float) * half


def _box_inside(points: np.ndarray, box: BoxPart) -> np.ndarray:
    """Are all of each pose's points (M, 8, 3) inside `box`? (M,) bools."""
    local = (points - box.center) @ np.asarray(box.axes).T
    return np.all(np.abs(local) <= np.asarray(box.half) + EPS, axis=(1, 2))


def _check_gate(gate, bounds: PoseBounds, rng) -> None:
    offsets = _poses(bounds, rng)
    c = np.asarray(gate.center, dtype=float)
    centres = c + offsets[:, :3]
    frames = _frames(
        gate.yaw + offsets[:, 3], gate.roll + offsets[:, 4], gate.pitch + offsets[:, 5]
    )
    real = gate_parts(gate)
    grown = gate_parts(gate, 0.0, bounds)  # the cover alone
    # the vectorised rigid motion is the model's own: gate_parts of a few moved gates agree
    for k in (0, 1, N + 63):
        moved = replace(
            gate,
            center=tuple(centres[k]),
            yaw=gate.yaw + offsets[k, 3],
            roll=gate.roll + offsets[k, 4],
            pitch=gate.pitch + offsets[k, 5],
        )
        for a, b in zip(gate_parts(moved), real, strict=False):
            if isinstance(a, BoxPart):
                local = np.asarray(b.axes) @ (b.center - c)
                assert np.allclose(a.center, centres[k] + frames[k].T @ local)
    for nominal, inflated in zip(real, grown, strict=True):
        assert nominal.name == inflated.name
        if isinstance(nominal, BoxPart):
            local = np.asarray(nominal.axes) @ (nominal.center - c)  # centre in u, n, w
            pts = _corners(np.asarray(nominal.half)) + local  # (8, 3) in u, n, w
            world = centres[:, None, :] + np.einsum("mji,kj->mki", frames, pts)
            inside = _box_inside(world, inflated)
        else:  # a support from the ground up to the moved frame's lowest corner
            assert isinstance(inflated, CylinderPart)
            k = gate.kind
            top = centres[:, 2] - (k.opening / 2 + k.frame_width) * (
                np.abs(frames[:, 0, 2]) + np.abs(frames[:, 2, 2])
            )
            if bounds.tilted or not gate.upright:
                s = k.opening / 2 + k.frame_width / 2
                xy = (centres - s * frames[:, 2])[:, :2]
            else:
                xy = centres[:, :2]
            across = np.hypot(*(xy - inflated.xy).T) + nominal.radius
            inside = (across <= inflated.radius + EPS) & (top <= inflated.z_high + EPS)
        bad = np.flatnonzero(~inside)
        assert not len(bad), f"{nominal.name}: pose {offsets[bad[0]]} leaves the inflated part"


@pytest.mark.parametrize("path", TRACKS, ids=lambda p: Path(p).name)
def test_every_true_pose_lies_inside_the_inflated_part(path):
    track = load_track(path)
    u = track.uncertainty
    rng = np.random.default_rng(19)
    checked = 0
    for i, gate in enumerate(track.gates):
        if not u.gate(i).exact:
            _check_gate(gate, u.gate(i), rng)
            checked += 1
    cover_only = Margins(0.0)
    for j, ob in enumerate(track.obstacles):
        b = u.obstacle(j)
        if b.exact:
            continue
        offsets = _poses(b, rng)
        grown = pole_part(j + 1, ob, cover_only, b)
        xy = np.asarray(ob.pos) + offsets[:, :2]
        top = ob.height + offsets[:, 2]
        across = np.hypot(*(xy - grown.xy).T) + ob.radius
        assert np.all(across <= grown.radius + EPS), f"pole {j + 1} leaves its inflation"
        assert np.all(top <= grown.z_high + EPS), f"pole {j + 1}'s top leaves its inflation"
        checked += 1
    if any(not b.exact for b in (*u.gates, *u.obstacles)):
        assert checked


def test_the_largest_single_axis_bound_was_not_enough():
    """The case of issue 19: a pole moved (-0.179, +0.171) within +-0.2 m bounds is 0.248 m
    from its nominal axis, beyond 0.2 m of inflation; the cover is the diagonal."""
    track = load_track("aer1217")
    b = track.uncertainty.obstacle(0)
    grown = pole_part(1, track.obstacles[0], Margins(0.0), b)
    assert math.hypot(-0.179, 0.171) > 0.2
    assert grown.radius - track.obstacles[0].radius == pytest.approx(math.hypot(0.2, 0.2))


def test_gate_yaw_is_in_the_cover():
    """A gate turned by its yaw bound alone moves its outer corners by the chord."""
    track = load_track(str(PEERS / "scg_level3.yaml"))
    gate = track.gates[0]
    yaw_only = PoseBounds.symmetric(yaw=0.15)
    bars = [p for p in gate_parts(gate, 0.0, yaw_only) if p.name.endswith("bar")]
    real = [p for p in gate_parts(gate) if p.name.endswith("bar")]
    grow = bars[0].half[0] - real[0].half[0]
    k = gate.kind
    corner = math.hypot(k.opening / 2 + k.frame_width, k.frame_depth / 2)
    assert grow == pytest.approx(2 * math.sin(0.15 / 2) * corner)
