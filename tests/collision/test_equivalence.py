"""The analytic checker against FCL on every shipped track, and scalar against batch.

Each case is labelled by the analytic test on the world grown by EPS and shrunk by EPS. Where
the two labels agree the case is clear of every surface by more than EPS and FCL must give that
answer; where they differ the case lies within EPS of a surface and FCL must sit between them
(shrunk => FCL => grown). One line per track (segments compared, disagreements, band cases)
goes to pytest's terminal summary as the `checker_agreement` user property (see
tests/conftest.py), which also travels from xdist workers to the controller.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from collision import World, kernel
from collision.fcl_backend import FclWorld
from experiments.tracks import default_track_path, load_track, shipped_tracks
from tests.collision.cases import hard_families, random_segments
from tests.conftest import AGREEMENT

EPS = 1e-5
N_RANDOM = 100_000


def _track_paths() -> list[str]:
    paths = dict.fromkeys([default_track_path(), *shipped_tracks()])
    return list(paths)


@cache
def _cases(path: str) -> dict:
    """Every case for one track: the families, the worlds, and all checkers' answers."""
    track = load_track(path)
    world = World.from_track(track)
    rng = np.random.default_rng(20261213)
    fams = {"random": random_segments(world, N_RANDOM, rng), **hard_families(world, rng)}
    names = np.concatenate([np.full(len(a), k, dtype=object) for k, (a, _) in fams.items()])
    p0 = np.concatenate([a for a, _ in fams.values()])
    p1 = np.concatenate([b for _, b in fams.values()])
    grown = World.from_track(track, grow=EPS)
    shrunk = World.from_track(track, grow=-EPS)
    fw = FclWorld.from_track(track)
    return {
        "track": track,
        "world": world,
        "names": names,
        "p0": p0,
        "p1": p1,
        "grown": grown,
        "shrunk": shrunk,
        "fcl": fw,
    }


def _sandwich(fcl_ans, lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """(bad, band): cases where FCL leaves [shrunk, grown], and cases within EPS of a surface."""
    band = lo != hi
    bad = (lo & ~fcl_ans) | (fcl_ans & ~hi)
    return bad, band


def _explain(c: dict, bad: np.ndarray, what: str) -> str:
    rows = np.flatnonzero(bad.reshape(len(c["p0"]), -1).any(axis=1))[:5]
    lines = [f"{what}: {int(bad.sum())} disagreements, e.g."]
    lines += [f"  {c['names'][i]}: {c['p0'][i].tolist()} -> {c['p1'][i].tolist()}" for i in rows]
    return "\n".join(lines)


def _label(path: str) -> str:
    return Path(path).stem


@pytest.mark.parametrize("path", _track_paths(), ids=_label)
def test_analytic_and_fcl_agree_outside_the_band(path: str, record_property) -> None:
    c = _cases(path)
    p0, p1 = c["p0"], c["p1"]
    lo = c["shrunk"].segments_collide(p0, p1)
    hi = c["grown"].segments_collide(p0, p1)
    exact = c["world"].segments_collide(p0, p1)
    assert not np.any(lo & ~hi), "shrinking the world made a case collide"
    bad_a, band = _sandwich(exact, lo, hi)
    assert not bad_a.any(), _explain(c, bad_a, "analytic outside [shrunk, grown]")
    # per part, so a wrong answer cannot hide behind another part's hit
    lo_p = c["shrunk"].segments_hit_parts(p0, p1)
    hi_p = c["grown"].segments_hit_parts(p0, p1)
    fcl_p = c["fcl"].segments_hit_parts(p0, p1)
    bad_p, band_p = _sandwich(fcl_p, lo_p, hi_p)
    assert not bad_p.any(), _explain(c, bad_p, "FCL vs analytic, per part")
    fw = c["fcl"]
    fcl_ans = fw._outside_arena(p0) | fw._outside_arena(p1) | fcl_p.any(axis=1)
    bad, _ = _sandwich(fcl_ans, lo, hi)
    assert not bad.any(), _explain(c, bad, "FCL vs analytic")
    # FclWorld's own early-exit query gives the same answers (every 4th case: it is the slow one)
    assert np.array_equal(fw.segments_collide(p0[::4], p1[::4]), fcl_ans[::4])
    differ = int((fcl_ans != exact).sum())
    by_family = {k: int(band[c["names"] == k].sum()) for k in dict.fromkeys(c["names"])}
    hard = ", ".join(f"{k} {v}" for k, v in by_family.items() if v)
    msg = (
        f"analytic vs FCL, {c['track'].name}: {len(p0)} segments "
        f"({len(p0) - N_RANDOM} hard cases), {fcl_p.size} segment-part pairs: "
        f"0 disagreements outside the {EPS:g} m band; {int(band.sum())} segments "
        f"({int(band_p.sum())} pairs) in the band, where shrunk => FCL => grown held "
        f"(FCL and exact analytic answers differ on {differ}). Band by family: {hard or 'none'}"
    )
    record_property(AGREEMENT, msg)


@pytest.mark.parametrize("path", _track_paths(), ids=_label)
def test_scalar_agrees_with_batch(path: str) -> None:
    c = _cases(path)
    w = c["world"]
    p0, p1 = c["p0"], c["p1"]
    batch = w.segments_collide(p0, p1)
    pairs = zip(p0.tolist(), p1.tolist(), strict=True)
    scalar = np.array([w.segment_collides(a, b) for a, b in pairs])
    differ = np.flatnonzero(batch != scalar)
    assert len(differ) == 0, _explain(c, batch != scalar, "scalar vs batch")
    # the grown and shrunk worlds too: they are the labels of every other test
    for other in (c["grown"], c["shrunk"]):
        b = other.segments_collide(p0[::7], p1[::7])
        pairs = zip(p0[::7].tolist(), p1[::7].tolist(), strict=True)
        s = [other.segment_collides(a, q) for a, q in pairs]
        assert np.array_equal(b, np.array(s))


@pytest.mark.parametrize("path", _track_paths(), ids=_label)
def test_points_agree_with_fcl_and_with_zero_length_segments(path: str) -> None:
    c = _cases(path)
    w, fw = c["world"], c["fcl"]
    pts = np.concatenate([c["p0"][::5], c["p1"][1::5]])
    batch = w.points_collide(pts)
    scalar = np.array([w.point_collides(p) for p in pts.tolist()])
    assert np.array_equal(batch, scalar)
    assert np.array_equal(batch, w.segments_collide(pts, pts))
    lo = c["shrunk"].points_collide(pts)
    hi = c["grown"].points_collide(pts)
    bad, band = _sandwich(fw.points_collide(pts), lo, hi)
    assert not bad.any(), f"FCL points vs analytic: {pts[bad][:5].tolist()}"
    print(f"points, {c['track'].name}: {len(pts)} points, 0 disagreements, {band.sum()} in band")


def _extreme_points(world: World) -> list[tuple[np.ndarray, np.ndarray]]:
    """(point, direction) per part and per axis direction: where the part reaches farthest
    along +-x, +-y, +-z, i.e. where it touches its own bounding box (the broad phase's)."""
    out = []
    for e in np.vstack([np.eye(3), -np.eye(3)]):
        for box in world.boxes:
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)
            corners = box.center + (signs * box.half) @ box.axes
            out.append((corners[np.argmax(corners @ e)], e))
        for cyl in world.cylinders:
            if e[2] == 0.0:
                z = 0.5 * (cyl.z_low + cyl.z_high)
                out.append((np.array([*(cyl.xy + cyl.radius * e[:2]), z]), e))
            else:
                out.append((np.array([*cyl.xy, cyl.z_high if e[2] > 0 else cyl.z_low]), e))
    return out


@pytest.mark.parametrize("path", _track_paths(), ids=_label)
def test_broad_phase_keeps_every_part_the_exact_test_hits(path: str) -> None:
    """The bounding-box cull (scene box, every part's box) must never drop a part the exact test
    hits: segments ending on each part's extreme point along every axis, where the part
    touches its bounding box, and 1e-12 m in and out, answer as all the exact tests would."""
    world = _cases(path)["world"]
    geo = world.geometry
    rng = np.random.default_rng(7)
    p0, p1 = [], []
    for p, e in _extreme_points(world):
        for delta in (-1e-12, 0.0, 1e-12):
            end = p + delta * e
            for _ in range(2):
                side = np.cross(e, rng.normal(size=3))
                p0.append(end + 0.6 * (0.5 * e + side / np.linalg.norm(side)))
                p1.append(end)
    p0, p1 = np.array(p0), np.array(p1)
    got = world.segments_collide(p0, p1)
    parts = world.segments_hit_parts(p0, p1)
    every = np.array(
        [
            [kernel.part_hits(*a, *b, geo, k) for k in range(len(world.parts))]
            for a, b in zip(p0.tolist(), p1.tolist(), strict=True)
        ]
    )
    order = geo[1][:, 1].astype(int)  # geometry rows -> part_names columns
    full = np.zeros_like(parts)
    full[:, order] = every
    assert np.array_equal(parts, full)
    in_arena = np.all(
        (p0 >= world.arena_low)
        & (p0 <= world.arena_high)
        & (p1 >= world.arena_low)
        & (p1 <= world.arena_high),
        axis=1,
    )
    assert np.array_equal(got, ~in_arena | full.any(axis=1))
    assert full[in_arena].any(axis=1).sum() > len(world.parts)  # the hits are really there
