"""The race path as a smooth curve: cubic splines per leg, straight through every gate.

The seed fitted one `CubicSpline` through all waypoints, which let the curve bulge into gate
frames. Here the path is cut at its through-gate segments: each leg between two gates is
densified and fitted on its own with `CubicSpline` over chord length, its end tangents clamped
to the directions of the gate segments it joins, and each gate segment stays a straight line.
The pieces meet with equal position and unit tangent (C1), so the curve crosses every gate along
its normal through the centre. The parameter `u` is the chord length of the densified waypoints
(close to arc length: |p'(u)| ~ 1); `timescale` turns it into time.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

_SAME_POINT = 1e-9


def densify(points: np.ndarray, max_spacing: float | Sequence[float]) -> np.ndarray:
    """Insert evenly spaced points so no two consecutive ones are more than `max_spacing` apart.

    `max_spacing` is one value or one per segment (so a stretch can be refined on its own).
    Original points are kept; exact duplicates are dropped.
    """
    pts = _dedupe(np.asarray(points, dtype=float).reshape(-1, 3))
    if len(pts) < 2:
        return pts
    spacing = np.broadcast_to(np.asarray(max_spacing, dtype=float), (len(pts) - 1,))
    if np.any(spacing <= 0):
        raise ValueError("max_spacing must be positive")
    out = [pts[:1]]
    for a, b, h in zip(pts[:-1], pts[1:], spacing, strict=True):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / h - 1e-9)))
        f = np.arange(1, n + 1)[:, None] / n
        out.append(a + f * (b - a))
    return np.concatenate(out)


def _dedupe(pts: np.ndarray) -> np.ndarray:
    if len(pts) < 2:
        return pts
    keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > _SAME_POINT])
    return pts[keep]


def drop_collinear(pts: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Remove interior points lying on the segment between their neighbours (within `tol`).

    Such points add nothing to the path's shape but pin the spline to its corners: a planner
    that returns its path interpolated every few millimetres would otherwise get a curve that
    turns on the spot. After this every planner's path is fitted from its corners alone.
    """
    keep = [0]
    for i in range(1, len(pts) - 1):
        a, b, c = pts[keep[-1]], pts[i], pts[i + 1]
        d = c - a
        L2 = float(d @ d)
        f = float((b - a) @ d) / L2 if L2 > 0 else 0.0
        if not (0.0 <= f <= 1.0 and np.linalg.norm(a + f * d - b) <= tol):
            keep.append(i)
    keep.append(len(pts) - 1)
    return pts[keep]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Piece:
    """One stretch of the race path: a leg (fitted) or a gate segment (straight)."""

    kind: str  # "leg" or "gate"
    points: np.ndarray  # (K, 3) the race-path rows it covers
    label: str  # "leg 2", "gate 3"
    mode: str = "spline"  # a leg: "spline", or "polyline" (its own straight segments)


def split_pieces(
    waypoints: np.ndarray, gate_segments: Sequence[tuple[int, int]], gate_ids: Sequence[int] = ()
) -> list[Piece]:
    """Cut the race path at its through-gate segments, in path order."""
    wp = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    pieces: list[Piece] = []
    cursor, leg = 0, 1
    for k, (i, j) in enumerate(gate_segments):
        if j != i + 1 or i < cursor:
            raise ValueError(f"gate segment {(i, j)} is not a consecutive pair in path order")
        if i > cursor:
            pieces.append(Piece("leg", drop_collinear(_dedupe(wp[cursor : i + 1])), f"leg {leg}"))
            leg += 1
        gid = gate_ids[k] if k < len(gate_ids) else k + 1
        pieces.append(Piece("gate", _dedupe(wp[i : j + 1]), f"gate {gid}"))
        cursor = j
    if cursor < len(wp) - 1:
        pieces.append(Piece("leg", drop_collinear(_dedupe(wp[cursor:])), f"leg {leg}"))
    return [p for p in pieces if len(p.points) >= 2]


@dataclass(frozen=True)
class PathCurve:
    """The geometric race path p(u), u in [0, length_u]: one piecewise cubic, C1 at the joins.

    `spans[k]` is the u-interval of `pieces[k]`; `knots` the parameters of all fitted waypoints;
    `stops` the parameters where the curve has a corner (a polyline leg's vertices), where the
    speed must be zero.
    """

    poly: PPoly
    pieces: tuple[Piece, ...]
    spans: tuple[tuple[float, float], ...]
    knots: np.ndarray
    knot_points: np.ndarray
    stops: np.ndarray

    @property
    def length_u(self) -> float:
        return float(self.poly.x[-1])

    def __call__(self, u: np.ndarray | float, nu: int = 0) -> np.ndarray:
        return self.poly(np.clip(u, 0.0, self.length_u), nu)

    def piece_at(self, u: float) -> int:
        for k, (_a, b) in enumerate(self.spans):
            if u <= b:
                return k
        return len(self.spans) - 1


def _leg_poly(
    pts: np.ndarray, t0: np.ndarray, t1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    cs = CubicSpline(u, pts, bc_type=((1, t0), (1, t1)))
    return cs.x, cs.c, u


def _line_poly(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _polyline_poly(np.array([a, b]))


def _polyline_poly(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Straight segments through `pts`, unit speed in u (C0 at the vertices)."""
    d = np.diff(pts, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    c = np.zeros((4, len(d), 3))
    c[2] = d / lengths[:, None]
    c[3] = pts[:-1]
    x = np.concatenate([[0.0], np.cumsum(lengths)])
    return x, c, x


def fit_curve(pieces: Sequence[Piece], spacing: Sequence[float | np.ndarray]) -> PathCurve:
    """Fit every leg (densified at its own `spacing`) and join the straight gate segments."""
    if not pieces:
        raise ValueError("a race path needs at least two distinct points")
    dirs = []
    for p in pieces:
        pts = _dedupe(p.points)
        dirs.append((_unit(pts[1] - pts[0]), _unit(pts[-1] - pts[-2])))
    xs, cs, knots, knot_pts, spans, stops = [], [], [], [], [], []
    offset = 0.0
    for k, p in enumerate(pieces):
        if p.kind == "gate":
            pts = _dedupe(p.points)
            x, c, u = _line_poly(pts[0], pts[-1])
            pts = pts[[0, -1]]
        elif p.mode == "polyline":
            pts = _dedupe(p.points)
            x, c, u = _polyline_poly(pts)
            stops.append(u + offset)
        else:
            pts = densify(p.points, spacing[k])
            # tangents: along the neighbouring gate segment, else along the leg's own end chord
            t0 = dirs[k - 1][1] if k > 0 and pieces[k - 1].kind == "gate" else dirs[k][0]
            gate_next = k + 1 < len(pieces) and pieces[k + 1].kind == "gate"
            t1 = dirs[k + 1][0] if gate_next else dirs[k][1]
            x, c, u = _leg_poly(pts, t0, t1)
        xs.append(x[:-1] + offset if k + 1 < len(pieces) else x + offset)
        cs.append(c)
        knots.append(u + offset)
        knot_pts.append(pts)
        spans.append((offset, offset + float(x[-1])))
        offset += float(x[-1])
    poly = PPoly(np.concatenate(cs, axis=1), np.concatenate(xs))
    knots_all = np.concatenate(knots)
    _, first = np.unique(np.round(knots_all, 12), return_index=True)
    return PathCurve(
        poly,
        tuple(pieces),
        tuple(spans),
        knots_all[np.sort(first)],
        np.concatenate(knot_pts)[np.sort(first)],
        np.unique(np.concatenate(stops)) if stops else np.zeros(0),
    )
