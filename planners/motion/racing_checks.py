"""What every shaped racing line is verified against, every <= 1 cm: the analytic
checker, a ground start that climbs first, the plan's side of every pole (the winding
of line against plan), the gates in order; and where it fails (the repairs' targets)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import PPoly

from collision import kernel
from collision.gates import (
    gates_passed,
    valid_crossings,
)
from collision.shapes import BoxPart, CylinderPart
from collision.world import World
from planners.motion.clearance import min_clearance
from planners.motion.curve import Trajectory
from planners.motion.racing_point_mass import PointMassLine, _guide_sections
from planners.motion.racing_shaping import GROUND_CLEAR, GROUND_REACH, Lift, _shaped

CHECK_SPACING = 0.01  # m: dense samples at most this far apart (at the line's top speed)


CHECK_GROW = 0.005  # m the search keeps beyond the line's margins (its check is coarser)


def dense_times(poly: PPoly, v_top: float) -> np.ndarray:
    """Times covering every interval with samples <= CHECK_SPACING apart at `v_top`."""
    x = poly.x
    per = np.maximum(1, np.ceil(np.diff(x) * max(v_top, 1e-3) / CHECK_SPACING).astype(int))
    parts = [x[i] + (x[i + 1] - x[i]) * np.arange(n) / n for i, n in enumerate(per)]
    return np.concatenate(parts + [x[-1:]])


def _winding(loop: np.ndarray, c: np.ndarray) -> float:
    d = loop[:, :2] - c
    ang = np.arctan2(d[:, 1], d[:, 0])
    step = np.diff(np.concatenate([ang, ang[:1]]))
    step = (step + np.pi) % (2 * np.pi) - np.pi
    return float(step.sum() / (2 * np.pi))


def guide_sections(guide: Trajectory) -> list[np.ndarray]:
    """The plan's spline sampled 200 times per gate-to-gate section (the homotopy's reference,
    the same every round)."""
    b = _guide_sections(guide)
    return [guide.states(np.linspace(b[s], b[s + 1], 200))[0] for s in range(len(b) - 1)]


def homotopy_problems(
    pts: np.ndarray,
    t: np.ndarray,
    section_times: np.ndarray,
    guide: Trajectory,
    world: World,
    sampled: list[np.ndarray] | None = None,
) -> list[tuple[int, int]]:
    """(section, pole index) where the line goes round a pole on the other side from the
    plan's spline (the loop line-then-spline-backwards winds round it); every pole of a
    section at once, `sampled` the spline's `guide_sections` if already made."""
    sampled = guide_sections(guide) if sampled is None else sampled
    poles = [(i, p) for i, p in enumerate(world.parts) if isinstance(p, CylinderPart)]
    if not poles:
        return []
    index = np.array([i for i, _ in poles])
    xy = np.array([p.xy for _, p in poles], dtype=float)  # (P, 2)
    z_high = np.array([p.z_high for _, p in poles], dtype=float)
    out = []
    for s in range(len(section_times) - 1):
        m = (t >= section_times[s]) & (t <= section_times[s + 1])
        if m.sum() < 2:
            continue
        g = sampled[s]
        line = pts[m]
        z_low = min(float(line[:, 2].min()), float(g[:, 2].min()))
        # over the top: no side to keep (the kernel judges the clearance)
        keep = (z_low <= z_high) & ~_over_all(line, xy, z_high) & ~_over_all(g, xy, z_high)
        if not keep.any():
            continue
        loop = np.concatenate([line, g[::-1]])
        for q in np.nonzero(keep & (np.abs(_windings(loop, xy[keep], keep)) > 0.5))[0]:
            out.append((s, int(index[q])))
    return out


def _over_all(pts: np.ndarray, xy: np.ndarray, z_high: np.ndarray) -> np.ndarray:
    """`_over` for every pole (P,): above it where the path comes nearest it."""
    d = np.linalg.norm(pts[:, None, :2] - xy[None], axis=2)  # (M, P)
    k = np.argmin(d, axis=0)
    return pts[k, 2] > z_high


def _windings(loop: np.ndarray, xy: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """`_winding` of the loop round every kept centre, as a (P,) array (0 where not kept)."""
    out = np.zeros(len(keep))
    d = loop[:, None, :2] - xy[None]  # (L, K, 2)
    ang = np.arctan2(d[..., 1], d[..., 0])
    step = np.diff(np.concatenate([ang, ang[:1]]), axis=0)
    step = (step + np.pi) % (2 * np.pi) - np.pi
    out[keep] = step.sum(axis=0) / (2 * np.pi)
    return out


def _missed_gates(pts, t, line: PointMassLine, shift: float, track) -> list[int]:
    """The gates of the order (their indices) the shaped line has no valid crossing of within
    0.3 s of its time on the line (the prefix `gates_passed` finds may take a later pass of a
    gate): all of them, so one repair round mends every one (measured: aer1217's order
    repeated to 32 gates missed 6 gates, mended one a round, 6 rounds of re-solve and
    verification); the last gate if each has one (the order fails otherwise)."""
    missed = []
    for k, (gid, tg) in enumerate(zip(track.order, line.gate_times() + shift, strict=True)):
        near = (t >= tg - 0.3) & (t <= tg + 0.3)
        idx = np.nonzero(near)[0]
        if len(idx) < 2 or not valid_crossings(pts[idx[0] : idx[-1] + 1], track.gate(gid)):
            missed.append(k)
    return missed or [len(track.order) - 1]


def _skims_ground(pts: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Indices of a ground start's samples below GROUND_CLEAR above it and further than
    GROUND_REACH from it sideways (none for a start in the air)."""
    start = np.asarray(start, dtype=float)
    if start[2] > GROUND_CLEAR:
        return np.zeros(0, dtype=int)
    low = pts[:, 2] < start[2] + GROUND_CLEAR
    wide = np.linalg.norm(pts[:, :2] - start[:2], axis=1) > GROUND_REACH
    return np.nonzero(low & wide)[0]


def _grown_geometry(world: World, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's geometry of `world`'s parts grown by `grow` (and its arena shrunk): what
    the search keeps its checked segments clear of."""
    boxes = [replace(p, half=p.half + grow) for p in world.parts if isinstance(p, BoxPart)]
    poles = [
        replace(p, radius=p.radius + grow, z_high=p.z_high + grow)
        for p in world.parts
        if isinstance(p, CylinderPart)
    ]
    return kernel.geometry(boxes, poles, world.arena_low + grow, world.arena_high - grow)


@dataclass(frozen=True)
class Shaped:
    """A point-mass line shaped and sampled for the checks: the shaped line, its time minus
    the point mass's (`shift`), the dense sample times and points (<= CHECK_SPACING apart) and
    the gate-to-gate sections' times on it."""

    poly: PPoly
    shift: float
    t: np.ndarray
    pts: np.ndarray
    sect_t: np.ndarray


@dataclass(frozen=True)
class LineChecks:
    """What the repair loop (and `_unstopped`) verifies every shaped line against, the same
    every round: the world (the analytic checker), the plan's spline (`guide`: the ground
    start, the homotopy) and its `guide_sections` (`sampled`), the track (the gates in order),
    a start in flight (`moving`: no ground to skim), the speed limit (the samples' spacing)
    and a ground start's climb."""

    world: World
    guide: Trajectory
    track: object
    sampled: list[np.ndarray]
    moving: bool
    v_max: float
    climb: Lift | None = None

    def shaped(self, line: PointMassLine, tau: float) -> Shaped:
        """`line` shaped (`_shaped`) and sampled every <= CHECK_SPACING."""
        poly, shift = _shaped(line, tau, self.moving, self.climb)
        top = float(np.linalg.norm(line.V, axis=1).max())
        t = dense_times(poly, max(top, self.v_max))
        sect_t = np.concatenate([[0.0], line.gate_times(), [line.times[-1]]]) + shift
        sect_t[0], sect_t[-1] = 0.0, poly.x[-1]
        return Shaped(poly, shift, t, poly(t), sect_t)


def _clean(line: PointMassLine, tau: float, checks: LineChecks) -> tuple[PPoly, float] | None:
    """The shaped line and its shift if it passes every check of the repair loop (no cut, a
    ground start that climbs first, the plan's side of every pole, the gates in order); None
    if not."""
    return _verified(line, tau, checks)[0]


def _verified(line: PointMassLine, tau: float, checks: LineChecks):
    """`_clean`, and where it fails: (the shaped line and its shift, or None; point-mass times
    where it fails: the cuts, the samples that skim the ground, a section that goes round a
    pole the other way (its ends), the gates missed)."""
    s = checks.shaped(line, tau)
    bad = np.nonzero(checks.world.segments_collide(s.pts[:-1], s.pts[1:]))[0]
    if len(bad):
        return None, s.t[bad] - s.shift
    low = np.zeros(0, dtype=int) if checks.moving else _skims_ground(s.pts, checks.guide.start)
    if len(low):
        return None, s.t[low] - s.shift
    wrong = homotopy_problems(s.pts, s.t, s.sect_t, checks.guide, checks.world, checks.sampled)
    if wrong:
        return None, np.array([s.sect_t[q] for i, _ in wrong for q in (i, i + 1)]) - s.shift
    if gates_passed(s.pts, checks.track) != list(checks.track.order):
        missed = _missed_gates(s.pts, s.t, line, s.shift, checks.track)
        return None, line.gate_times()[missed]
    return (s.poly, s.shift), np.zeros(0)


def _way_down(line: PointMassLine, world: World) -> float:
    """The clearance (m, < 0 inside a part's cover) of the column below the line's end, where
    a flight lands: dropping a stop changes where a free end brakes to rest, and must not bring
    that column nearer the parts (measured: lsy-level0's line then ended over gate 4's stand)."""
    end = line.P[-1]
    z = np.linspace(float(world.arena_low[2]), float(end[2]), 24)
    column = np.column_stack([np.full_like(z, end[0]), np.full_like(z, end[1]), z])
    return min_clearance(column, world.parts)[0]
