"""The analytic checker against FCL on every shipped track, and scalar against batch.

Each case is labelled by the analytic test on the world grown by EPS and shrunk by EPS. Where
the two labels agree the case is clear of every surface by more than EPS and FCL must give that
answer; where they differ the case lies within EPS of a surface and FCL must sit between them
(shrunk => FCL => grown). The count of such band cases is reported per track as a
`CheckerAgreement` warning, so it is readable in the normal pytest output.
"""

from __future__ import annotations

import warnings
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from collision import World
from collision.fcl_backend import FclWorld
from experiments.tracks import default_track_path, load_track, shipped_tracks
from tests.collision.cases import hard_families, random_segments

EPS = 1e-5
N_RANDOM = 100_000


class CheckerAgreement(UserWarning):
    """Not a problem: the equivalence report, shown in pytest's warnings summary."""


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
        "track": track, "world": world, "names": names, "p0": p0, "p1": p1,
        "grown": grown, "shrunk": shrunk, "fcl": fw,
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
def test_analytic_and_fcl_agree_outside_the_band(path: str) -> None:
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
    print(msg)
    warnings.warn(msg, CheckerAgreement, stacklevel=1)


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


def _cull_boundary_segments(world: World, rng: np.random.Generator) -> tuple:
    """Long segments (the scalar path culls those by a ball per box, a disc per cylinder) that
    touch each box only at a corner, where the ball touches it, and each cylinder's side
    along a tangent, where the disc touches it; exactly there and 1e-12 m in and out."""
    a, b, inside = [], [], []
    for box in world.boxes:
        for signs in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3):
            corner = box.center + (signs * box.half) @ box.axes
            out = (corner - box.center) / np.linalg.norm(corner - box.center)
            u = np.cross(out, rng.normal(size=3))
            u /= np.linalg.norm(u)
            for delta in (-1e-12, 0.0, 1e-12):
                p = corner + delta * out
                a.append(p - 0.6 * u)
                b.append(p + 0.6 * u)
                inside.append(delta < 0)
    for cyl in world.cylinders:
        for theta in rng.uniform(0, 2 * np.pi, 8):
            out = np.array([np.cos(theta), np.sin(theta), 0.0])
            u = np.array([-out[1], out[0], rng.uniform(-0.5, 0.5)])
            z = rng.uniform(cyl.z_low, cyl.z_high)
            for delta in (-1e-12, 0.0, 1e-12):
                p = np.array([*cyl.xy, z]) + (cyl.radius + delta) * out
                a.append(p - 0.6 * u)
                b.append(p + 0.6 * u)
                inside.append(delta < 0)
    return np.array(a), np.array(b), np.array(inside)


@pytest.mark.parametrize("path", _track_paths(), ids=_label)
def test_scalar_cull_keeps_every_part_the_exact_test_hits(path: str) -> None:
    """The scalar path's ball and disc cull (long segments only) must never drop a part the
    exact test hits: on the cull's own boundary its answers are the batch path's, bit for bit."""
    world = _cases(path)["world"]
    p0, p1, inside = _cull_boundary_segments(world, np.random.default_rng(7))
    batch = world.segments_collide(p0, p1)
    scalar = np.array([world.segment_collides(a, b)
                       for a, b in zip(p0.tolist(), p1.tolist(), strict=True)])
    assert np.array_equal(batch, scalar), _explain(
        {"p0": p0, "p1": p1, "names": np.full(len(p0), "cull boundary")}, batch != scalar,
        "scalar vs batch")
    in_arena = np.all((p0 >= world.arena_low) & (p0 <= world.arena_high)
                      & (p1 >= world.arena_low) & (p1 <= world.arena_high), axis=1)
    assert in_arena[inside].sum() > 50 and scalar[inside & in_arena].all()
