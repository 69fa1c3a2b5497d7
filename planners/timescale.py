"""Time along the curve: the fastest speed profile under v_max and a_max, or the seed's fixed gain.

`optimal`: over dense samples of arc length s, the speed v(s) is capped by v_max and by the
centripetal limit v²·κ <= a_max, and the tangential acceleration may use what the centripetal
part leaves of a_max (|a|² = a_t² + (v²κ)² <= a_max², the "friction circle"). A forward pass from
rest accelerates as hard as allowed, a backward pass from rest at the end brakes as late as
allowed; their minimum is the time-optimal profile for these constraints on the sampled path
(the discretised TOPP solution for a point mass). `gain`: the seed's scaling, duration =
length / gain, the path parameter spread evenly in time with zero velocity at both ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PPoly

from planners.spline import PathCurve

SAMPLE_STEP = 0.01  # metres of path between speed-profile samples
CHECK_ROUNDS = 6  # re-profiling rounds that take out the interpolation's acceleration overshoot
ACC_TOLERANCE = 1e-3


@dataclass(frozen=True)
class CurveSamples:
    """Dense samples of the curve: parameter, arc length, |p'(u)| and curvature."""

    u: np.ndarray
    s: np.ndarray
    sigma: np.ndarray
    kappa: np.ndarray
    stop: np.ndarray  # bool: a corner of the curve, the speed must be zero there


def sample_curve(curve: PathCurve, step: float = SAMPLE_STEP) -> CurveSamples:
    """Samples every `step` of parameter within each piece, piece ends included."""
    grids = []
    for a, b in curve.spans:
        n = max(1, int(np.ceil((b - a) / step)))
        grids.append(np.linspace(a, b, n + 1)[:-1])
    u = np.concatenate(grids + [[curve.length_u]])
    if len(curve.stops):  # corners join the grid exactly (grid points within 1e-9 give way)
        near = np.min(np.abs(u[:, None] - curve.stops[None, :]), axis=1) < 1e-9
        u = np.union1d(u[~near], curve.stops)
    d1 = curve(u, 1)
    sigma = np.linalg.norm(d1, axis=1)
    # curvature jumps at the joins (a leg's end vs a straight gate segment): take both sides
    kappa = np.maximum(_curvature(curve, u), _curvature(curve, u - 1e-9))
    pts = curve(u)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    stop = np.isin(u, curve.stops)
    return CurveSamples(u, s, sigma, kappa, stop)


def _curvature(curve: PathCurve, u: np.ndarray) -> np.ndarray:
    d1, d2 = curve(u, 1), curve(u, 2)
    sigma = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
    return np.linalg.norm(np.cross(d1, d2), axis=1) / sigma**3


def optimal_speed(samples: CurveSamples, v_max: float, a_max: float) -> np.ndarray:
    """Fastest v(s) from rest to rest with v <= v_max and |a| <= a_max (friction circle)."""
    if v_max <= 0 or a_max <= 0:
        raise ValueError("v_max and a_max must be positive")
    s, kappa = samples.s, samples.kappa
    # a sample's own curvature and its neighbours': the speed must fit the worst of them
    k_env = kappa.copy()
    k_env[1:] = np.maximum(k_env[1:], kappa[:-1])
    k_env[:-1] = np.maximum(k_env[:-1], kappa[1:])
    cap = np.minimum(v_max, np.sqrt(a_max / np.maximum(k_env, 1e-12)))
    cap[samples.stop] = 0.0
    ds = np.diff(s)
    n = len(s)

    def sweep(order: range, step: np.ndarray) -> np.ndarray:
        v = cap.copy()
        first = order[0]
        v[first] = 0.0
        prev = first
        for i in order[1:]:
            lat = v[prev] ** 2 * max(k_env[prev], k_env[i])
            a_t = np.sqrt(max(a_max**2 - lat**2, 0.0))
            v[i] = min(cap[i], np.sqrt(v[prev] ** 2 + 2.0 * a_t * step[min(i, prev)]))
            prev = i
        return v

    fwd = sweep(range(n), ds)
    bwd = sweep(range(n - 1, -1, -1), ds)
    return np.minimum(fwd, bwd)


def times_from_speed(s: np.ndarray, v: np.ndarray) -> np.ndarray:
    """t(s) for piecewise-constant tangential acceleration between samples."""
    mean = 0.5 * (v[:-1] + v[1:])
    dt = np.diff(s) / np.maximum(mean, 1e-9)
    return np.concatenate([[0.0], np.cumsum(dt)])


def optimal_time_map(
    curve: PathCurve, samples: CurveSamples, v_max: float, a_max: float
) -> PPoly:
    """u(t) as a C1 cubic Hermite spline through the optimal profile's samples.

    Interpolating between samples lets the acceleration overshoot a_max by a few per cent where
    the profile switches between braking and cornering; the profile is recomputed with the limit
    lowered by the measured overshoot until the trajectory, sampled every 1 ms, respects a_max.
    """
    a_eff = a_max
    for _ in range(CHECK_ROUNDS):
        v = optimal_speed(samples, v_max, a_eff)
        t = times_from_speed(samples.s, v)
        time_map = CubicHermiteSpline(t, samples.u, v / np.maximum(samples.sigma, 1e-12))
        peak = peak_acceleration(curve, time_map)
        if peak <= a_max * (1 + ACC_TOLERANCE):
            break
        a_eff *= a_max / peak
    return time_map


def peak_acceleration(curve: PathCurve, time_map: PPoly, dt: float = 0.001) -> float:
    """max |p''(t)| over times `dt` apart (and at every sample time of the map)."""
    t = np.union1d(np.arange(0.0, time_map.x[-1], dt), time_map.x)
    u = time_map(t)
    ud, udd = time_map(t, 1), time_map(t, 2)
    acc = curve(u, 2) * (ud**2)[:, None] + curve(u, 1) * udd[:, None]
    return float(np.linalg.norm(acc, axis=1).max())


def gain_time_map(curve: PathCurve, samples: CurveSamples, gain: float) -> PPoly:
    """The seed's scaling: knots at t = arc length / gain, clamped (zero velocity) at the ends."""
    if gain <= 0:
        raise ValueError("gain must be positive")
    s_knots = np.interp(curve.knots, samples.u, samples.s)
    return CubicSpline(s_knots / gain, curve.knots, bc_type="clamped")
