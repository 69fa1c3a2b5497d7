"""Time along the curve: the fastest speed profile under v_max and a_max, or the seed's fixed gain.

`optimal`: over samples of the curve, the speed v(s) is capped by v_max and by the centripetal
limit v²·κ <= a_max, and the tangential acceleration may use what the centripetal part leaves of
a_max (|a|² = a_t² + (v²κ)² <= a_max², the "friction circle"). A forward pass from rest
accelerates as hard as allowed, a backward pass from rest at the end brakes as late as allowed;
their minimum is the time-optimal profile for these constraints on the sampled path (the
discretised TOPP solution for a point mass). `gain`: the seed's scaling, duration =
length / gain, the path parameter spread evenly in time with zero velocity at both ends.

The samples must resolve the curvature: a leg that leaves a gate and turns straight back (the
planner's next waypoint a few cm behind the exit) is fitted with a near-cusp whose curvature
peaks at ~3e4 1/m within 1e-3 m of parameter. A fixed 1 cm grid steps over that peak, the
profile passes it 15x too fast, and the interpolated trajectory spikes to hundreds of m/s².
So the grid is refined where the tangent turns, or the curvature or |p'(u)| bend, between
samples, and every interval carries the largest curvature seen on it. What the interpolation
of u(t) still overshoots is taken out where it happens: the limit is lowered on the offending
intervals only, never along the whole path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly

from collision.compiled import compiled
from planners.motion.spline import PathCurve

SAMPLE_STEP = 0.01  # metres of path parameter between samples before refinement
MAX_TURN = 0.02  # rad: the tangent turns at most this much between consecutive samples
KAPPA_TOL = 0.05  # curvature at an interval's midpoint within 5% of its ends' mean (+ 0.05 /m)
SIGMA_TOL = 0.02  # |p'(u)| likewise within 2%
MIN_DU = 1e-7  # refinement stops at intervals this short in u
REFINE_ROUNDS = 40
CHECK_ROUNDS = 30  # rounds that lower the limit where the interpolated trajectory overshoots
CHECK_POINTS = 9  # points per interval (ends included, one-sided) where |a| is measured
ACC_TOLERANCE = 1e-3
LOWER_MARGIN = 0.995  # lower a little below the measured ratio so the rounds converge


@dataclass(frozen=True)
class CurveSamples:
    """Samples of the curve: parameter, arc length, |p'(u)| and curvature.

    `kappa` is the larger of the one-sided curvatures at each sample (they differ at the joins of
    a leg and a straight gate segment); `kappa_span[i]` the largest curvature seen on the interval
    from sample i to i+1 (its ends and midpoint), which bounds the curvature inside it because the
    grid is refined until the curvature is nearly linear across every interval.
    """

    u: np.ndarray
    s: np.ndarray
    sigma: np.ndarray
    kappa: np.ndarray
    stop: np.ndarray  # bool: a corner of the curve, the speed must be zero there
    kappa_span: np.ndarray


def _local(pp: PPoly, j: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Interval j's polynomial of `pp` at x: one-sided at breakpoints, whatever side j is on."""
    c = pp.c.reshape(pp.c.shape[0], pp.c.shape[1], -1)
    out = _horner(
        np.ascontiguousarray(c),
        pp.x,
        np.asarray(j, dtype=np.int64),
        np.asarray(x, dtype=float).ravel(),
    )
    return out.reshape((len(out),) + pp.c.shape[2:])


@compiled
def _horner(c: np.ndarray, breaks: np.ndarray, j: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Horner's rule per point on its own interval's coefficients (compiled: the refits of a
    replan evaluate the curve at tens of thousands of points)."""
    out = np.zeros((len(j), c.shape[2]))
    for n in range(len(j)):
        dx = x[n] - breaks[j[n]]
        for d in range(c.shape[2]):
            acc = 0.0
            for k in range(c.shape[0]):
                acc = acc * dx + c[k, j[n], d]
            out[n, d] = acc
    return out


@dataclass(frozen=True)
class _Geometry:
    """The curve's first two derivatives, evaluated one piece at a time."""

    d1: PPoly
    d2: PPoly

    @classmethod
    def of(cls, curve: PathCurve) -> _Geometry:
        return cls(curve.poly.derivative(1), curve.poly.derivative(2))

    def piece(self, u: np.ndarray) -> np.ndarray:
        j = np.searchsorted(self.d1.x, u, side="right") - 1
        return np.clip(j, 0, len(self.d1.x) - 2)

    def at(self, j: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Unit tangent, |p'(u)| and curvature of piece j at u."""
        tangent, sigma, bend = _frame(_local(self.d1, j, u), _local(self.d2, j, u))
        return tangent, sigma, bend / np.maximum(sigma, 1e-12) ** 3


@compiled
def _frame(d1: np.ndarray, d2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit tangent, |p'| and |p' x p''| per row (compiled: numpy's per-call overhead on
    3-vectors dominated the refinement rounds; the curvature's cube stays numpy's, bit for bit)."""
    n = d1.shape[0]
    tangent, sigma, bend = np.empty((n, 3)), np.empty(n), np.empty(n)
    for i in range(n):
        x, y, z = d1[i, 0], d1[i, 1], d1[i, 2]
        cx = y * d2[i, 2] - z * d2[i, 1]
        cy = z * d2[i, 0] - x * d2[i, 2]
        cz = x * d2[i, 1] - y * d2[i, 0]
        sigma[i] = np.sqrt(x * x + y * y + z * z)
        safe = max(sigma[i], 1e-12)
        bend[i] = np.sqrt(cx * cx + cy * cy + cz * cz)
        tangent[i, 0], tangent[i, 1], tangent[i, 2] = x / safe, y / safe, z / safe
    return tangent, sigma, bend


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=1), np.sum(a * b, axis=1))


def sample_curve(curve: PathCurve, step: float = SAMPLE_STEP) -> CurveSamples:
    """Samples every `step` of parameter within each piece (piece ends and corners included),
    refined by bisection until every interval turns less than MAX_TURN and its curvature and
    |p'(u)| are nearly linear across it."""
    grids = []
    for a, b in curve.spans:
        n = max(1, int(np.ceil((b - a) / step)))
        grids.append(np.linspace(a, b, n + 1)[:-1])
    u = np.concatenate(grids + [[curve.length_u]])
    # every breakpoint of the curve (corners, joins, spline knots) joins the grid exactly, grid
    # points within 1e-9 giving way, so each interval lies inside one polynomial piece
    breaks = np.union1d(curve.poly.x, curve.stops)
    i = np.searchsorted(breaks, u)
    below, above = breaks[np.maximum(i - 1, 0)], breaks[np.minimum(i, len(breaks) - 1)]
    near = np.minimum(np.abs(u - below), np.abs(u - above)) < 1e-9
    u = np.union1d(u[~near], breaks)
    geo = _Geometry.of(curve)
    # only intervals made by the last round's splits are tested again: an interval that passed
    # keeps its ends, so it would pass every later round too (the same grid as testing all)
    a, b = u[:-1], u[1:]
    for _ in range(REFINE_ROUNDS):
        m = 0.5 * (a + b)
        j = geo.piece(m)
        (ta, sa, ka), (tm, sm, km), (tb, sb, kb) = geo.at(j, a), geo.at(j, m), geo.at(j, b)
        turn = _angle(ta, tm) + _angle(tm, tb)
        k_big = np.maximum(np.maximum(ka, kb), km)
        bent = np.abs(km - 0.5 * (ka + kb)) > KAPPA_TOL * k_big + 0.05
        stretched = np.abs(sm - 0.5 * (sa + sb)) > SIGMA_TOL * np.maximum(np.maximum(sa, sb), sm)
        split = (turn > MAX_TURN) | bent | stretched
        split &= (b - a) > MIN_DU
        if not split.any():
            break
        u = np.concatenate([u, m[split]])
        a = np.concatenate([a[split], m[split]])
        b = np.concatenate([m[split], b[split]])
    u = np.sort(u)
    a, b = u[:-1], u[1:]
    m = 0.5 * (a + b)
    j = geo.piece(m)
    (_, sigma_a, ka), (_, _, km), (_, _, kb) = geo.at(j, a), geo.at(j, m), geo.at(j, b)
    kappa_span = np.maximum(np.maximum(ka, kb), km)
    # a sample's curvature: the larger one-sided value (a leg's end vs a straight gate segment)
    kappa = np.zeros(len(u))
    kappa[:-1] = ka
    kappa[1:] = np.maximum(kappa[1:], kb)
    sigma = np.append(sigma_a, np.linalg.norm(curve(u[-1:], 1), axis=1))
    pts = curve(u)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    stop = np.isin(u, curve.stops)
    return CurveSamples(u, s, sigma, kappa, stop, kappa_span)


def optimal_speed(
    samples: CurveSamples, v_max: float, a_max: float | np.ndarray, v_start: float = 0.0
) -> np.ndarray:
    """Fastest v(s) from rest to rest with v <= v_max and |a| <= a_max (friction circle).
    `v_start` > 0 starts at that speed instead (a replanned trajectory taking over in flight),
    as far as the limits and the braking the path needs allow.

    `a_max` is one value or one per sample (lowered locally by `optimal_time_map`). Each step
    solves for the speed at which the friction circle is met exactly at the faster end of the
    interval with the interval's largest curvature, so the centripetal part the step assumes is
    the largest it reaches (an explicit step would under-count it by 2·a_t·ds·κ).
    """
    if v_max <= 0 or np.any(np.asarray(a_max) <= 0):
        raise ValueError("v_max and a_max must be positive")
    s = samples.s
    n = len(s)
    a_lim = np.broadcast_to(np.asarray(a_max, dtype=float), (n,))
    k_span = samples.kappa_span
    a_span = np.minimum(a_lim[:-1], a_lim[1:])
    # a sample's speed must fit the curvature of both intervals it touches
    k_env = samples.kappa.copy()
    k_env[:-1] = np.maximum(k_env[:-1], k_span)
    k_env[1:] = np.maximum(k_env[1:], k_span)
    a_env = a_lim.copy()
    a_env[:-1] = np.minimum(a_env[:-1], a_span)
    a_env[1:] = np.minimum(a_env[1:], a_span)
    cap2 = np.minimum(v_max**2, a_env / np.maximum(k_env, 1e-12))
    cap2[samples.stop] = 0.0
    # per interval, v² at the far end q from v² = P at the near end (h = 2 ds): the step
    # (q - P) / h = sqrt(a² - (q κ)²) gives q = (P + h sqrt(a² - κ²P² + h²κ²a²)) / (1 + h²κ²)
    h = 2.0 * np.diff(s)
    k2, a2 = k_span**2, a_span**2
    den = 1.0 + h**2 * k2
    fwd = _sweep(cap2, h, k2, a2, den, min(v_start, v_max) ** 2, True)
    bwd = _sweep(cap2, h, k2, a2, den, 0.0, False)
    return np.sqrt(np.maximum(np.minimum(fwd, bwd), 0.0))


@compiled
def _sweep(
    cap2: np.ndarray,
    h: np.ndarray,
    k2: np.ndarray,
    a2: np.ndarray,
    den: np.ndarray,
    first: float,
    forward: bool,
) -> np.ndarray:
    """One pass of `optimal_speed` (forward from `first`, or backward from rest): v² per
    sample, each step the friction-circle solution capped by `cap2` (compiled: a replan refits
    thousands of samples in flight)."""
    n = len(cap2)
    q = cap2.copy()
    i0 = 0 if forward else n - 1
    q[i0] = min(first, cap2[i0]) if first else 0.0
    prev = i0
    for step in range(1, n):
        i = step if forward else n - 1 - step
        j = min(i, prev)
        p = q[prev]
        left = a2[j] - k2[j] * p * p  # what the centripetal part leaves at the near end
        if left > 0.0:
            p = (p + h[j] * (left + h[j] ** 2 * k2[j] * a2[j]) ** 0.5) / den[j]
        q[i] = min(cap2[i], p)
        prev = i
    return q


def times_from_speed(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """t(s) for piecewise-constant tangential acceleration between samples."""
    mean = 0.5 * (v[:-1] + v[1:])
    dt = np.diff(s) / np.maximum(mean, 1e-9)
    return np.concatenate([[0.0], np.cumsum(dt)])


def interval_acceleration(curve: PathCurve, time_map: PPoly, points: int = CHECK_POINTS):
    """|p''(t)| at `points` times across every interval of `time_map`, each interval evaluated
    with its own polynomial (u''(t) of a C1 map jumps at the knots: both sides count).

    Returns (t, |a|) with shape (intervals, points).
    """
    x = time_map.x
    nint = len(x) - 1
    j = np.repeat(np.arange(nint), points)
    f = np.tile(np.linspace(0.0, 1.0, points), nint)
    t = x[j] + f * (x[j + 1] - x[j])
    d1, d2 = time_map.derivative(1), time_map.derivative(2)
    u = np.clip(_local(time_map, j, t), 0.0, curve.length_u)
    ud, udd = _local(d1, j, t), _local(d2, j, t)
    # the curve piece of each interval (its knots are breakpoints of the curve, so one piece)
    geo = _Geometry.of(curve)
    k = np.repeat(geo.piece(time_map(0.5 * (x[:-1] + x[1:]))), points)
    acc = _local(geo.d2, k, u) * (ud**2)[:, None] + _local(geo.d1, k, u) * udd[:, None]
    return t.reshape(nint, points), np.linalg.norm(acc, axis=1).reshape(nint, points)


def optimal_time_map(
    curve: PathCurve, samples: CurveSamples, v_max: float, a_max: float, v_start: float = 0.0
) -> PPoly:
    """u(t) as a C1 cubic Hermite spline through the optimal profile's samples.

    Interpolating u(t) between samples can overshoot a_max slightly (|p'(u)| and the direction
    change inside an interval, the profile switches between braking and cornering). Each round
    measures |a| across every interval and, on the intervals above a_max only, lowers the limit
    by the measured ratio and recomputes the profile; the rest of the path keeps its speed.
    """
    a_lim = np.full(len(samples.u), float(a_max))
    slope_floor = np.maximum(samples.sigma, 1e-12)
    for _ in range(CHECK_ROUNDS):
        v = optimal_speed(samples, v_max, a_lim, v_start)
        t = times_from_speed(samples.s, v)
        time_map = CubicHermiteSpline(t, samples.u, v / slope_floor)
        peak = interval_acceleration(curve, time_map)[1].max(axis=1)
        over = np.nonzero(peak > a_max * (1 + ACC_TOLERANCE))[0]
        if not len(over):
            break
        ratio = LOWER_MARGIN * a_max / peak[over]
        for end in (over, over + 1):
            np.minimum.at(a_lim, end, a_lim[end] * ratio)
    return time_map


def peak_acceleration(curve: PathCurve, time_map: PPoly, dt: float = 0.001) -> float:
    """max |p''(t)| over times `dt` apart and across every interval of the map (both sides of
    each knot)."""
    t = np.arange(0.0, time_map.x[-1], dt)
    u = time_map(t)
    ud, udd = time_map(t, 1), time_map(t, 2)
    acc = curve(u, 2) * (ud**2)[:, None] + curve(u, 1) * udd[:, None]
    grid = float(np.linalg.norm(acc, axis=1).max()) if len(t) else 0.0
    return max(grid, float(interval_acceleration(curve, time_map)[1].max()))


def gain_time_map(curve: PathCurve, samples: CurveSamples, gain: float) -> PPoly:
    """The seed's scaling: knots at t = arc length / gain, clamped (zero velocity) at the ends."""
    if gain <= 0:
        raise ValueError("gain must be positive")
    s_knots = np.interp(curve.knots, samples.u, samples.s)
    return CubicSpline(s_knots / gain, curve.knots, bc_type="clamped")
