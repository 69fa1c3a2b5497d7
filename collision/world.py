"""The World: a track's inflated parts and arena, with the analytic checker over them.

Built once from a `Track`; parts come from `collision.parts`, the single source of geometry.
A point collides inside (or on) an inflated part or outside the arena; a segment collides when
any of its points does. `grow` adds a further margin on every face of every part (a cylinder's
bottom drops by it too) and shrinks the arena by the same amount: the equivalence tests use it
to label cases near a surface (grow = +eps and -eps bracket every surface, the ground included).

Broad phase (both paths): parts' bounding boxes, padded by 1e-9 m so rounding can never make the
cull drop a pair the exact test would hit, are rasterised once onto a coarse xy grid. The batch
path first asks a summed-area table of that grid (and the z range of all parts) whether a
segment's box can meet any part at all (O(1) per segment), then compares the remaining
segments' boxes with every part's in x and y, runs a slab test of each surviving segment
against the part's box, and the exact tests only on the pairs that survive. The scalar path
looks up the parts whose boxes meet the segment's cell range (cached per range) and tests only
those; for a segment longer than 0.5 m it first drops parts it passes wide of (a padded ball
around each box, a padded disc around each cylinder in xy), 35-40% off long segments.
Up to `_SMALL` segments per call (a planner's candidate parents and rewires; up to `_LOOP`
of them simply go one by one through the scalar path) the grid and slab stages cost more than
they save (their NumPy calls have a fixed cost of ~1 us each):
the batch path then compares the segments' boxes with every part's box in one expression and
runs the exact tests on the surviving pairs, vectorised (`analytic.box_pairs`,
`analytic.segment_cylinder`) when there are many, or `collision.scalar`'s float tests per pair
when there are few (a vectorised exact test costs ~80 us whatever its size). All these tests do
the same floating-point operations in the same order, so every route gives the same answers
(tests/collision/test_small_batch.py). Culling only ever drops pairs whose boxes are disjoint,
or which a padded ball or disc around the part clears, so answers are those of the exact
tests alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from collision import analytic, scalar
from collision.base import PartsWorld

_PAD = 1e-9  # bounding-box padding (m): far above rounding, far below any part size
_CHUNK = 32768  # segments per batch step: keeps temporaries in cache
_BATCH_CELL = 0.05  # m, grid cell of the batch path's summed-area table
_SCALAR_CELL = 0.25  # m, grid cell of the scalar path's part lists
_RANGE_CACHE = 200_000  # cell ranges remembered by the scalar path
_MAX_CELLS = 2**18  # bounds the batch grid: its xy table stays <= ~1 MB as int32
_LOOP = 8  # up to this many segments per call, one scalar call each (0.2-0.7x the small batch)
_SMALL = 64  # up to this many segments per call, the small-batch path (no grid, no slabs)
_BALL_PAD = 1e-9  # m and relative: far above rounding (~1e-15 m here), far below any margin
_CULL_LEN2 = 0.5**2  # scalar path: segments longer than this (m, squared) are culled by balls
_FEW_PAIRS = 64  # small batch: per-pair float tests while 3 x box pairs + cylinder pairs <= this
_FEW_WEIGHT_BOX = 3  # a float box test costs ~3x a float cylinder test


def _ball_r2(half: np.ndarray) -> float:
    """Squared radius of a ball around a box of half extents `half`, padded outward."""
    r = math.sqrt(float(half[0]) ** 2 + float(half[1]) ** 2 + float(half[2]) ** 2)
    return _disc_r2(r)


def _disc_r2(r: float) -> float:
    """`r` squared after padding outward: a cull must never drop a part the exact test hits."""
    return (r * (1.0 + _BALL_PAD) + _BALL_PAD) ** 2


@dataclass(frozen=True)
class _Grid:
    """A uniform xy grid; `cells` maps coordinates to clipped cell indices (monotone)."""

    x0: float
    y0: float
    inv: float
    nx: int
    ny: int

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, cell: float) -> _Grid:
        nx = max(1, math.ceil((hi[0] - lo[0]) / cell) + 1)
        ny = max(1, math.ceil((hi[1] - lo[1]) / cell) + 1)
        return cls(float(lo[0]), float(lo[1]), 1.0 / cell, nx, ny)

    def cells(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        i = np.clip(np.floor((x - self.x0) * self.inv), 0, self.nx - 1).astype(np.intp)
        j = np.clip(np.floor((y - self.y0) * self.inv), 0, self.ny - 1).astype(np.intp)
        return i, j

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """Scalar twin of `cells` (same arithmetic, so the same cell)."""
        i = min(max(math.floor((x - self.x0) * self.inv), 0), self.nx - 1)
        j = min(max(math.floor((y - self.y0) * self.inv), 0), self.ny - 1)
        return i, j


@dataclass(frozen=True)
class _Voxels:
    """A uniform grid; `cells` maps coordinates to clipped cell indices (monotone)."""

    origin: tuple[float, float, float]
    inv: float
    n: tuple[int, int, int]

    @classmethod
    def covering(cls, lo: np.ndarray, hi: np.ndarray, cell: float) -> _Voxels:
        # coarser cells for a large arena, so the xy table stays small (<= ~_MAX_CELLS cells)
        extent = np.maximum(np.asarray(hi, float) - np.asarray(lo, float), cell)
        cell = max(cell, float(np.sqrt(extent[0] * extent[1] / _MAX_CELLS)))
        n = tuple(max(1, math.ceil((hi[k] - lo[k]) / cell) + 1) for k in range(3))
        return cls(tuple(float(v) for v in lo), 1.0 / cell, n)

    def cells(self, x: np.ndarray, axis: int) -> np.ndarray:
        # clip, then truncate (= floor on values >= 0): the same function for parts and
        # segments; fmax/fmin send NaN to cell 0 (NaN segments are outside the arena anyway)
        v = (x - self.origin[axis]) * self.inv
        return np.fmin(np.fmax(v, 0.0), self.n[axis] - 1).astype(np.intp)


@dataclass
class World(PartsWorld):
    """The analytic checker over a track's inflated parts (see the module docstring)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        boxes, cyls = self.boxes, self.cylinders
        self.box_center = np.array([b.center for b in boxes], dtype=float).reshape(-1, 3)
        self.box_axes = np.array([b.axes for b in boxes], dtype=float).reshape(-1, 3, 3)
        self.box_half = np.array([b.half for b in boxes], dtype=float).reshape(-1, 3)
        self.cyl_xy = np.array([c.xy for c in cyls], dtype=float).reshape(-1, 2)
        self.cyl_r = np.array([c.radius for c in cyls], dtype=float)
        self.cyl_r2 = self.cyl_r * self.cyl_r
        self.cyl_low = np.array([c.z_low for c in cyls], dtype=float)
        self.cyl_high = np.array([c.z_high for c in cyls], dtype=float)
        self._build_broad_phase()
        self._scalar_parts = self._scalar_table()
        self._scalar_tests = [(e[6], e[7]) for e in self._scalar_parts]  # (test, args) per part

    # ---- broad phase ------------------------------------------------------------------------
    def _build_broad_phase(self) -> None:
        ordered = [*self.boxes, *self.cylinders]
        self._aabb_lo = np.array([p.aabb()[0] for p in ordered], dtype=float).reshape(-1, 3) - _PAD
        self._aabb_hi = np.array([p.aabb()[1] for p in ordered], dtype=float).reshape(-1, 3) + _PAD
        lo = np.minimum(self.arena_low, self._aabb_lo.min(axis=0, initial=np.inf))
        hi = np.maximum(self.arena_high, self._aabb_hi.max(axis=0, initial=-np.inf))
        # batch: summed-area table of "some part's box touches this xy cell", and the z range
        # that holds every part
        self._vox = _Voxels.covering(lo, hi, _BATCH_CELL)
        v = self._vox
        occupied = np.zeros(v.n[:2], dtype=np.int32)
        c0 = [v.cells(self._aabb_lo[:, k], k) for k in range(2)]
        c1 = [v.cells(self._aabb_hi[:, k], k) for k in range(2)]
        for a, b, c, d in zip(c0[0], c1[0], c0[1], c1[1], strict=True):
            occupied[a : b + 1, c : d + 1] = 1
        table = np.zeros((v.n[0] + 1, v.n[1] + 1), dtype=np.int32)
        table[1:, 1:] = occupied.cumsum(axis=0).cumsum(axis=1)
        self._table = table.ravel()
        self._z_range = (
            float(self._aabb_lo[:, 2].min(initial=np.inf)),
            float(self._aabb_hi[:, 2].max(initial=-np.inf)),
        )
        # structure of arrays, one contiguous column per component, for cheap gathers
        self._lo_cols = tuple(np.ascontiguousarray(self._aabb_lo[:, k]) for k in range(3))
        self._hi_cols = tuple(np.ascontiguousarray(self._aabb_hi[:, k]) for k in range(3))
        axes9 = self.box_axes.reshape(-1, 9)
        self._box_cols = (
            tuple(np.ascontiguousarray(self.box_center[:, k]) for k in range(3)),
            tuple(np.ascontiguousarray(axes9[:, k]) for k in range(9)),
            tuple(np.ascontiguousarray(self.box_half[:, k]) for k in range(3)),
        )
        self._cyl_cols = (
            np.ascontiguousarray(self.cyl_xy[:, 0]), np.ascontiguousarray(self.cyl_xy[:, 1]),
            self.cyl_r2, self.cyl_low, self.cyl_high,
        )
        # scalar: a coarser grid; part lists per cell range are built on demand and cached
        self._scalar_grid = _Grid.covering(lo, hi, _SCALAR_CELL)
        s = self._scalar_grid
        self._cells_lo = [s.cell(float(x), float(y)) for x, y in self._aabb_lo[:, :2]]
        self._cells_hi = [s.cell(float(x), float(y)) for x, y in self._aabb_hi[:, :2]]
        self._ranges: dict[tuple[int, int, int, int], tuple] = {}
        self._scalar_cells = (s.x0, s.y0, s.inv, s.nx - 1, s.ny - 1)
        self._arena = tuple(float(v) for v in (*self.arena_low, *self.arena_high))
        # small batches: per-part rows gathered in one indexing call each
        self._nb = len(self.boxes)
        self._box_faces = np.ascontiguousarray(np.stack((-self.box_half, self.box_half), axis=1))
        # (6, 1, parts): a segment's (max, -min) >= these <=> its box meets the part's
        self._cull = np.concatenate((self._aabb_lo.T, -self._aabb_hi.T))[:, None, :].copy()
        self._arena_cull = np.concatenate((self.arena_high, -self.arena_low))[:, None]

    def _near(self, slo: tuple, shi: tuple) -> np.ndarray:
        """(N,) bool: the segments' boxes meet some occupied cell and the parts' z range."""
        v = self._vox
        t = self._table
        w = v.n[1] + 1
        i0, j0 = v.cells(slo[0], 0), v.cells(slo[1], 1)
        i1, j1 = v.cells(shi[0], 0), v.cells(shi[1], 1)
        i0 *= w
        i1 += 1
        i1 *= w
        j1 += 1
        near = t[i1 + j1] - t[i0 + j1] - t[i1 + j0] + t[i0 + j0] > 0
        near &= shi[2] >= self._z_range[0]
        near &= slo[2] <= self._z_range[1]
        return near

    def _pairs(self, p0: np.ndarray, p1: np.ndarray, arena: bool = False) -> tuple:
        """(rows, parts, hit, outside): pairs that survive the broad phase with the exact answer;
        with `arena`, segments with an endpoint outside the arena are flagged and skipped."""
        e = np.zeros(0, dtype=np.intp)
        a = tuple(np.ascontiguousarray(p0[:, k]) for k in range(3))
        b = tuple(np.ascontiguousarray(p1[:, k]) for k in range(3))
        slo = tuple(np.minimum(a[k], b[k]) for k in range(3))
        shi = tuple(np.maximum(a[k], b[k]) for k in range(3))
        outside = None
        if arena:
            lo_a, hi_a = self.arena_low, self.arena_high
            inside = (slo[0] >= lo_a[0]) & (shi[0] <= hi_a[0])
            inside &= (slo[1] >= lo_a[1]) & (shi[1] <= hi_a[1])
            inside &= (slo[2] >= lo_a[2]) & (shi[2] <= hi_a[2])
            outside = ~inside  # NaN coordinates count as outside, as in the scalar path
        if len(self._aabb_lo) == 0 or len(p0) == 0:
            return e, e, np.zeros(0, dtype=bool), outside
        near = self._near(slo, shi)
        if arena:
            near &= inside
        rows = np.flatnonzero(near)
        if len(rows) == 0:
            return e, e, np.zeros(0, dtype=bool), outside
        lo, hi = self._lo_cols, self._hi_cols
        # x and y boxes only (cheap comparisons on the (rows, parts) table); z is in the slabs
        overlap = shi[0][rows, None] >= lo[0]
        overlap &= slo[0][rows, None] <= hi[0]
        overlap &= shi[1][rows, None] >= lo[1]
        overlap &= slo[1][rows, None] <= hi[1]
        r, k = np.divmod(np.flatnonzero(overlap), len(lo[0]))
        r = rows[r]
        # segment against the part's box (slabs): drops most pairs of long, diagonal segments
        a_r = tuple(c[r] for c in a)
        d_r = tuple(b[i][r] - a_r[i] for i in range(3))
        keep = analytic.segment_aabb(a_r, d_r, tuple(c[k] for c in lo), tuple(c[k] for c in hi))
        r, k = r[keep], k[keep]
        hit = np.zeros(len(r), dtype=bool)
        nb = len(self.boxes)
        isbox = k < nb
        if isbox.any():
            rb, kb = r[isbox], k[isbox]
            hit[isbox] = analytic.segment_box(
                tuple(c[rb] for c in a), tuple(c[rb] for c in b),
                *(tuple(c[kb] for c in cols) for cols in self._box_cols),
            )
        if not isbox.all():
            rc, kc = r[~isbox], k[~isbox] - nb
            hit[~isbox] = analytic.segment_cylinder(
                tuple(c[rc] for c in a), tuple(c[rc] for c in b),
                *(c[kc] for c in self._cyl_cols),
            )
        return r, k, hit, outside

    def _candidates(self, p0: np.ndarray, p1: np.ndarray, arena: bool) -> tuple:
        """Small batches' broad phase: (rows, parts, outside) of the pairs whose boxes meet.

        One comparison of the segments' boxes with every part's replaces the grid and slab
        culls, whose fixed cost dominates below ~100 segments. Boxes are stacked as (max, -min)
        so that "boxes meet" and "inside the arena" are each one comparison and one reduction,
        with the parts on the last axis to keep NumPy's inner loops long."""
        ext = np.empty((6, len(p0)))
        np.maximum(p0.T, p1.T, out=ext[:3])
        np.minimum(p0.T, p1.T, out=ext[3:])
        np.negative(ext[3:], out=ext[3:])
        overlap = (ext[:, :, None] >= self._cull).all(axis=0)
        outside = None
        if arena:
            # NaN coordinates count as outside, as in the scalar path
            inside = (ext <= self._arena_cull).all(axis=0)
            overlap &= inside[:, None]
            outside = ~inside
        rows, parts = np.nonzero(overlap)
        return rows, parts, outside

    def _few_pairs(self, parts: np.ndarray) -> bool:
        """Whether the per-pair float tests beat the vectorised ones: at ~1-2 us per NumPy call
        a vectorised exact test costs ~80 us whatever its size, a float box test ~3.5 us, a
        float cylinder test ~1.2 us (measured on forest.toml)."""
        if _FEW_WEIGHT_BOX * len(parts) <= _FEW_PAIRS:
            return True  # even if every pair is a box (skips the count)
        n_box = int(np.count_nonzero(parts < self._nb))
        return _FEW_WEIGHT_BOX * n_box + (len(parts) - n_box) <= _FEW_PAIRS

    def _exact_pairs(self, p0: np.ndarray, p1: np.ndarray, rows: np.ndarray,
                     parts: np.ndarray) -> np.ndarray:
        """Vectorised exact tests on gathered (segment, part) pairs (columns as `part_names`)."""
        hit = np.zeros(len(rows), dtype=bool)
        nb = self._nb
        isbox = parts < nb
        with np.errstate(divide="ignore", invalid="ignore"):
            if isbox.any():
                rb, kb = rows[isbox], parts[isbox]
                hit[isbox] = analytic.box_pairs(p0[rb], p1[rb], self.box_axes[kb],
                                                self.box_center[kb], self.box_half[kb],
                                                self._box_faces[kb])
            if not isbox.all():
                rc, kc = rows[~isbox], parts[~isbox] - nb
                a, b = p0[rc], p1[rc]
                hit[~isbox] = analytic.segment_cylinder(
                    (a[:, 0], a[:, 1], a[:, 2]), (b[:, 0], b[:, 1], b[:, 2]),
                    *(c[kc] for c in self._cyl_cols))
        return hit

    def _small_collide(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        rows, parts, out = self._candidates(p0, p1, arena=True)
        if len(rows) == 0:
            return out
        if not self._few_pairs(parts):
            out[rows[self._exact_pairs(p0, p1, rows, parts)]] = True
            return out
        # a few pairs: the scalar path's float tests (bit-identical), a row stops at its first hit
        a, b = p0.tolist(), p1.tolist()
        tests = self._scalar_tests
        hit = out.tolist()
        for r, k in zip(rows.tolist(), parts.tolist(), strict=True):
            if not hit[r]:
                test, args = tests[k]
                hit[r] = test(a[r], b[r], *args)
        return np.array(hit, dtype=bool)

    def _small_hit_parts(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        out = np.zeros((len(p0), len(self.parts)), dtype=bool)
        rows, parts, _ = self._candidates(p0, p1, arena=False)
        if len(rows) == 0:
            return out
        if self._few_pairs(parts):
            a, b = p0.tolist(), p1.tolist()
            tests = self._scalar_tests
            hit = np.array([tests[k][0](a[r], b[r], *tests[k][1])
                            for r, k in zip(rows.tolist(), parts.tolist(), strict=True)],
                           dtype=bool)
        else:
            hit = self._exact_pairs(p0, p1, rows, parts)
        out[rows[hit], parts[hit]] = True
        return out

    # ---- batch path -------------------------------------------------------------------------
    def _outside_arena(self, p: np.ndarray) -> np.ndarray:
        return ~np.all((p >= self.arena_low) & (p <= self.arena_high), axis=1)  # NaN: outside

    def segments_hit_parts(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N, P) bool: which part each segment meets (columns as `part_names`)."""
        p0, p1 = self._as_segments(p0, p1)
        out = np.zeros((len(p0), len(self.parts)), dtype=bool)
        if len(p0) <= _SMALL:
            return self._small_hit_parts(p0, p1)
        for s in range(0, len(p0), _CHUNK):
            rows, k, hit, _ = self._pairs(p0[s : s + _CHUNK], p1[s : s + _CHUNK])
            out[s + rows[hit], k[hit]] = True
        return out

    def segments_collide(self, p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
        """(N,) bool for segments p0[i] -> p1[i]: arena, then every part, vectorised."""
        p0, p1 = self._as_segments(p0, p1)
        if len(p0) <= _LOOP:  # the scalar path, which counts its own checks
            one = self.segment_collides
            return np.array([one(a, b) for a, b in zip(p0.tolist(), p1.tolist(), strict=True)],
                            dtype=bool)
        self.segment_checks += len(p0)
        if len(p0) <= _SMALL:
            return self._small_collide(p0, p1)
        out = np.empty(len(p0), dtype=bool)
        for s in range(0, len(p0), _CHUNK):
            rows, _, hit, res = self._pairs(p0[s : s + _CHUNK], p1[s : s + _CHUNK], arena=True)
            res[rows[hit]] = True
            out[s : s + _CHUNK] = res
        return out

    def points_collide(self, p: np.ndarray) -> np.ndarray:
        """(N,) bool: point inside an inflated part or outside the arena."""
        p = np.asarray(p, dtype=float).reshape(-1, 3)
        q = tuple(p[:, k, None] for k in range(3))
        inb = analytic.point_box(q, *(tuple(c[None] for c in cols) for cols in self._box_cols))
        inc = analytic.point_cylinder(q, *(c[None] for c in self._cyl_cols))
        return self._outside_arena(p) | inb.any(axis=1) | inc.any(axis=1)

    # ---- scalar path ------------------------------------------------------------------------
    def _scalar_table(self) -> list[tuple]:
        """(box lo xyz, box hi xyz, test, args) per part, all plain floats, in column order."""
        tests: list[tuple] = []
        for b in self.boxes:
            center = tuple(float(v) for v in b.center)
            axes = tuple(tuple(float(v) for v in row) for row in b.axes)
            tests.append((scalar.segment_hits_box, (center, axes, tuple(float(v) for v in b.half))))
        for k, c in enumerate(self.cylinders):
            args = (float(c.xy[0]), float(c.xy[1]), float(self.cyl_r2[k]), float(c.z_low),
                    float(c.z_high))
            tests.append((scalar.segment_hits_cylinder, args))
        # a ball around each part (for a vertical cylinder a disc in xy, kz = 0), padded far
        # past rounding, culls long segments whose box meets the part's box while the segment
        # passes wide of it: a dozen flops inline instead of a call to the exact test
        balls = [(*(float(v) for v in b.center), _ball_r2(b.half), 1.0) for b in self.boxes]
        balls += [(float(c.xy[0]), float(c.xy[1]), 0.0, _disc_r2(float(c.radius)), 0.0)
                  for c in self.cylinders]
        return [
            (*(float(v) for v in lo), *(float(v) for v in hi), test, args, ball)
            for lo, hi, (test, args), ball in zip(self._aabb_lo, self._aabb_hi, tests, balls,
                                                  strict=True)
        ]

    def _parts_for(self, i0: int, i1: int, j0: int, j1: int) -> tuple:
        """Scalar-table entries whose boxes meet cells [i0, i1] x [j0, j1] (cached)."""
        key = (i0, i1, j0, j1)
        found = self._ranges.get(key)
        if found is None:
            found = tuple(
                entry
                for entry, (a, c), (b, d) in zip(
                    self._scalar_parts, self._cells_lo, self._cells_hi, strict=True
                )
                if a <= i1 and b >= i0 and c <= j1 and d >= j0
            )
            if len(self._ranges) < _RANGE_CACHE:
                self._ranges[key] = found
        return found

    def segment_collides(self, p0: Sequence[float], p1: Sequence[float]) -> bool:
        """One segment, plain floats: the path OMPL's motion validator takes."""
        self.segment_checks += 1
        x0, y0, z0 = float(p0[0]), float(p0[1]), float(p0[2])
        x1, y1, z1 = float(p1[0]), float(p1[1]), float(p1[2])
        ax0, ay0, az0, ax1, ay1, az1 = self._arena
        if not (
            ax0 <= x0 <= ax1 and ay0 <= y0 <= ay1 and az0 <= z0 <= az1
            and ax0 <= x1 <= ax1 and ay0 <= y1 <= ay1 and az0 <= z1 <= az1
        ):
            return True
        sx0, sx1 = (x0, x1) if x0 <= x1 else (x1, x0)
        sy0, sy1 = (y0, y1) if y0 <= y1 else (y1, y0)
        sz0, sz1 = (z0, z1) if z0 <= z1 else (z1, z0)
        # cells of the segment's box: coordinates are >= the grid origin here (inside the
        # arena), so int() is floor, exactly as `_Grid.cell` computed the parts' cells
        gx, gy, inv, nx, ny = self._scalar_cells
        key = (
            int((sx0 - gx) * inv), min(int((sx1 - gx) * inv), nx),
            int((sy0 - gy) * inv), min(int((sy1 - gy) * inv), ny),
        )
        found = self._ranges.get(key)
        if found is None:
            found = self._parts_for(*key)
        if not found:
            return False
        a, b = (x0, y0, z0), (x1, y1, z1)
        dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
        len2_xy = dx * dx + dy * dy
        len2 = len2_xy + dz * dz
        if len2 <= _CULL_LEN2:  # short: a part whose box it meets is near, the ball is no help
            for bx0, by0, bz0, bx1, by1, bz1, test, args, _ in found:
                if sx1 < bx0 or sx0 > bx1 or sy1 < by0 or sy0 > by1 or sz1 < bz0 or sz0 > bz1:
                    continue
                if test(a, b, *args):
                    return True
            return False
        for bx0, by0, bz0, bx1, by1, bz1, test, args, ball in found:
            if sx1 < bx0 or sx0 > bx1 or sy1 < by0 or sy0 > by1 or sz1 < bz0 or sz0 > bz1:
                continue
            # the segment's nearest point to the ball's centre (in xy for a disc)
            cx, cy, cz, r2, kz = ball
            ox, oy = cx - x0, cy - y0
            if kz:
                oz, l2 = cz - z0, len2
                t = ox * dx + oy * dy + oz * dz
            else:
                oz, l2, t = 0.0, len2_xy, ox * dx + oy * dy
            t = 0.0 if t <= 0.0 or l2 == 0.0 else (1.0 if t >= l2 else t / l2)
            ox, oy, oz = ox - t * dx, oy - t * dy, oz - t * kz * dz
            if ox * ox + oy * oy + oz * oz > r2:
                continue
            if test(a, b, *args):
                return True
        return False

    def point_collides(self, p: Sequence[float]) -> bool:
        """One point: a zero-length segment."""
        return self.segment_collides(p, p)
