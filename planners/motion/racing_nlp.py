"""One round of the racing line's nonlinear program: multiple shooting in CasADi, solved by IPOPT.

The lap is cut into segments (takeoff -> gate 1, gate 1 -> gate 2, ..., last gate -> the end),
each with its own free duration T_i split into N_i equal steps. The state at every node is a
decision variable and consecutive nodes are tied by the exact integral of a piecewise-constant
input (no integration error, so the dense trajectory is the polynomial the solver saw):

- `jerk` model (what the flight flies): state p, v, a; input jerk. The line is a C2 piecewise
  cubic: continuous acceleration, bounded jerk, so the attitude loop can follow it.
- `point-mass` model (the reference): state p, v; input acceleration; |v| <= v_max and
  |a| <= a_max only. Piecewise-constant input on a grid restricts the motion, so it is an
  optimum of that grid, not a bound.
- `bound` model (a lower bound of the lap): only what every continuous motion with |v| <=
  v_max and |a| <= a_max satisfies between samples (|dv| <= a h, |dp - h (v0 + v1)/2| <=
  a h^2/4), parts as halfspaces at the samples only, no margins: a relaxation, so its optimum
  is below every feasible lap in the homotopy (up to IPOPT's local optimality).

Gates are equality constraints at segment ends (in the plane, inside the opening shrunk by the
inflation, crossing speed along the plan's direction); parts are the linear halfspaces of
`planners.motion.corridor`; the objective is the time to the last gate plus a small weight on
the tail and on the input's energy (which picks one line among equally fast ones).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from planners.motion.corridor import Halfspaces

GRAVITY = 9.81
MODELS = ("jerk", "point-mass", "bound")
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass(frozen=True)
class GateConstraint:
    center: np.ndarray
    frame: np.ndarray  # rows u, n, w
    half: float  # half of the opening left after inflation and margin
    direction: float  # +1: cross along +n, -1: against it


@dataclass(frozen=True)
class Problem:
    """Everything one round needs besides the guess and the planes."""

    model: str
    counts: np.ndarray  # (S,) steps per segment; gate i is at the end of segment i (i < S-1)
    start: np.ndarray
    end: np.ndarray | None  # fixed final position (the track's goal) or free
    gates: tuple[GateConstraint, ...]
    arena_low: np.ndarray
    arena_high: np.ndarray
    v_max: float
    a_max: float
    jerk_max: float
    thrust_accel_max: float | None
    max_tilt: float | None
    min_gate_speed: float
    tail_weight: float
    smoothing: float
    trust: float
    max_iter: int
    tol: float = 1e-7  # IPOPT's (scaled) optimality tolerance
    acceptable_tol: float = 1e-5


@dataclass(frozen=True)
class State:
    """Node values: p, v, a (3, N+1) (a unused by the point mass), input u (3, N), T (S,)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    T: np.ndarray

    def steps(self, counts: np.ndarray) -> np.ndarray:
        return np.repeat(self.T / counts, counts)

    def times(self, counts: np.ndarray) -> np.ndarray:
        return np.concatenate([[0.0], np.cumsum(self.steps(counts))])


@dataclass(frozen=True)
class Outcome:
    state: State
    status: str
    iterations: int
    seconds: float  # wall
    cpu_seconds: float  # this process's CPU time (the machine may be shared)
    objective: float

    @property
    def ok(self) -> bool:
        return self.status in SUCCESS


def gate_nodes(counts: np.ndarray) -> np.ndarray:
    """Node index of each gate crossing: the end of every segment but the tail."""
    return np.cumsum(counts)[:-1]


def solve_round(prob: Problem, guess: State, planes: Halfspaces, warm: bool = False) -> Outcome:
    """Build and solve one round from `guess`, with the trust region around its positions.

    `warm`: the guess is a previous round's solution, nearly optimal: start the barrier small
    so IPOPT does not first push every node away from its active constraints."""
    jerk = prob.model == "jerk"
    counts = np.asarray(prob.counts, dtype=int)
    S, N = len(counts), int(counts.sum())
    opti = ca.Opti()
    P, V, U = opti.variable(3, N + 1), opti.variable(3, N + 1), opti.variable(3, N)
    A = opti.variable(3, N + 1) if jerk else None
    T = opti.variable(S)
    E = np.zeros((S, N))
    E[np.repeat(np.arange(S), counts), np.arange(N)] = 1.0 / np.repeat(counts, counts)
    h = ca.repmat(ca.mtimes(T.T, ca.DM(E)), 3, 1)  # (3, N) step of every interval
    p0, v0 = P[:, :-1], V[:, :-1]
    if jerk:
        a0 = A[:, :-1]
        opti.subject_to(P[:, 1:] == p0 + v0 * h + a0 * h**2 / 2 + U * h**3 / 6)
        opti.subject_to(V[:, 1:] == v0 + a0 * h + U * h**2 / 2)
        opti.subject_to(A[:, 1:] == a0 + U * h)
        # |v| is quadratic between nodes: hold it at the midpoints too
        mid = v0 + a0 * h / 2 + U * h**2 / 8
        opti.subject_to(ca.sum1(mid**2) <= prob.v_max**2)
        opti.subject_to(ca.sum1(A**2) <= prob.a_max**2)  # |a| is linear between nodes
        opti.subject_to(ca.sum1(U**2) <= prob.jerk_max**2)
        thrust = A + ca.repmat(ca.DM([0.0, 0.0, GRAVITY]), 1, N + 1)
        if prob.thrust_accel_max is not None:
            opti.subject_to(ca.sum1(thrust**2) <= prob.thrust_accel_max**2)
        if prob.max_tilt is not None:
            opti.subject_to(thrust[2, :] >= 0)
            opti.subject_to(
                thrust[0, :] ** 2 + thrust[1, :] ** 2
                <= np.tan(prob.max_tilt) ** 2 * thrust[2, :] ** 2
            )
        opti.subject_to(A[:, 0] == 0)
        opti.subject_to(A[:, N] == 0)
        energy = ca.sum2(ca.sum1(U**2) * h[0, :]) / prob.jerk_max**2
    elif prob.model == "bound":
        # what every continuous motion with |a| <= a_max satisfies between its samples:
        # |dv| <= a h and |dp - h (v0 + v1) / 2| <= a h^2 / 4 (the trapezoid's error)
        dv = V[:, 1:] - v0
        dp = P[:, 1:] - p0 - h * (v0 + V[:, 1:]) / 2
        opti.subject_to(ca.sum1(dv**2) <= (prob.a_max * h[0, :]) ** 2)
        opti.subject_to(ca.sum1(dp**2) <= (prob.a_max * h[0, :] ** 2 / 4) ** 2)
        opti.subject_to(ca.vec(U) == 0)
        energy = 0
    else:
        opti.subject_to(P[:, 1:] == p0 + v0 * h + U * h**2 / 2)
        opti.subject_to(V[:, 1:] == v0 + U * h)
        opti.subject_to(ca.sum1(U**2) <= prob.a_max**2)  # v is linear between nodes
        energy = ca.sum2(ca.sum1(U**2) * h[0, :]) / prob.a_max**2
    opti.subject_to(ca.sum1(V**2) <= prob.v_max**2)
    opti.subject_to(P[:, 0] == prob.start)
    opti.subject_to(V[:, 0] == 0)
    opti.subject_to(V[:, N] == 0)
    if prob.end is not None:
        opti.subject_to(P[:, N] == prob.end)
    for k, g in zip(gate_nodes(counts), prob.gates, strict=True):
        local = ca.mtimes(ca.DM(g.frame), P[:, int(k)] - g.center)
        opti.subject_to(local[1] == 0)
        opti.subject_to(opti.bounded(-g.half, local[0], g.half))
        opti.subject_to(opti.bounded(-g.half, local[2], g.half))
        speed = g.direction * ca.dot(ca.DM(g.frame[1]), V[:, int(k)])
        opti.subject_to(speed >= prob.min_gate_speed)
    lo = np.repeat(prob.arena_low[:, None], N + 1, axis=1)
    hi = np.repeat(prob.arena_high[:, None], N + 1, axis=1)
    opti.subject_to(opti.bounded(lo, P, hi))
    box_lo = np.maximum(lo, guess.p - prob.trust)
    box_hi = np.minimum(hi, guess.p + prob.trust)
    opti.subject_to(opti.bounded(box_lo, P, box_hi))
    if len(planes.node):
        cols = 3 * planes.node[:, None] + np.arange(3)[None, :]
        rows = np.repeat(np.arange(len(planes.node)), 3)
        G = ca.DM.triplet(
            rows.tolist(),
            cols.ravel().tolist(),
            planes.normal.ravel().tolist(),
            len(planes.node),
            3 * (N + 1),
        )
        opti.subject_to(ca.mtimes(G, ca.vec(P)) >= planes.offset)
    opti.subject_to(T >= 1e-3 * counts)
    lap = ca.sum1(T[: S - 1])
    opti.minimize(lap + prob.tail_weight * T[S - 1] + prob.smoothing * energy)
    opti.set_initial(P, guess.p)
    opti.set_initial(V, guess.v)
    opti.set_initial(U, guess.u)
    opti.set_initial(T, guess.T)
    if jerk:
        opti.set_initial(A, guess.a)
    opts = {
        "print_time": False,
        "expand": True,
        "ipopt.print_level": 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": int(prob.max_iter),
        "ipopt.tol": prob.tol,
        "ipopt.acceptable_tol": prob.acceptable_tol,
        "ipopt.acceptable_iter": 5,
        "ipopt.acceptable_constr_viol_tol": 1e-6,
    }
    if warm:
        opts.update({"ipopt.mu_init": 1e-4, "ipopt.bound_push": 1e-6, "ipopt.bound_frac": 1e-6})
    opti.solver("ipopt", opts)
    t0 = time.perf_counter()
    c0 = time.process_time()
    try:
        sol = opti.solve()
        val = sol.value
    except RuntimeError:
        val = opti.debug.value
    seconds = time.perf_counter() - t0
    cpu = time.process_time() - c0
    stats = opti.stats()
    state = State(
        np.asarray(val(P)).reshape(3, N + 1),
        np.asarray(val(V)).reshape(3, N + 1),
        np.asarray(val(A)).reshape(3, N + 1) if jerk else np.zeros((3, N + 1)),
        np.asarray(val(U)).reshape(3, N),
        np.asarray(val(T)).reshape(S),
    )
    return Outcome(
        state,
        str(stats.get("return_status", "unknown")),
        int(stats.get("iter_count", 0)),
        seconds,
        cpu,
        float(val(lap)),
    )
