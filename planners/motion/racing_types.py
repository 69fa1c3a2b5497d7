"""The racing line's shared values: its options, its record, the method name, the gate error.

Apart from `planners.motion.racing_line` so the CasADi refinement
(`planners.motion.racing_refine`) can use them without importing the line that calls it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from planners.errors import FlightError

METHOD = "time-optimal"


class UnflyableGate(FlightError):
    """A gate the line cannot cross within the limits at all (exit 4, no fallback)."""


@dataclass(frozen=True)
class RacingOptions:
    """Tuning of the racing line (fast line and `--refine`); the defaults fly every shipped
    track (`python -m experiments.perf.racing_line`)."""

    node_spacing: float = 0.12  # refine: m of the initial trajectory per node
    jerk_per_acc: float = 10.0  # jerk limit = this x a_max (1/s), unless jerk_max is given
    jerk_max: float | None = None  # m/s^3, |j|
    thrust_accel_max: float | None = None  # |a + g e_z| <= this (m/s^2): collective thrust/mass
    max_tilt: float | None = None  # rad from vertical of the thrust the line asks for
    min_gate_speed: float = 0.3  # m/s along the crossing direction at every gate
    margin: float = 0.03  # refine: m kept from every inflated part at its nodes
    line_margin: float = 0.01  # fast line: m kept inside every opening and from the frames
    repair_step: float = 0.02  # refine: m added to the margin of nodes around a corner cut
    repairs: int = 12  # rounds of repairs at most (refine: margin rounds)
    fixes_per_round: int = 64  # fast line: cuts repaired per round (the first ones)
    # fast line: waypoints each side of a repair's change re-solved (5; narrower lose lap time)
    repair_reach: int = 5
    # fast line: the search (a grid of velocities per waypoint, narrowed round after round)
    grid: int = 3  # speeds, yaws and pitches per waypoint in each round
    grid_rounds: int = 12  # rounds of the graph search per solve
    warm_rounds: int = 6  # rounds of a re-solve after a repair (from the last solution)
    share_steps: int = 3  # balancing steps of each segment's acceleration shares
    total_limit_s: float = 1.5  # CPU seconds of the whole line (solves and repairs) at most
    unstops: int = 4  # fast line: added waypoints it stops at, dropped where it is faster so
    # fast line: rounds of moving the windows that pin it under it (`_slid`); 1 and 1 halving:
    # a second round of each gained 0.05 s on low-loop and forest, 0 on aer1217, for up to
    # +50 % of the line's CPU (aer1217 0.13 -> 0.20-0.25 s, over its 0.2 s)
    slides: int = 1
    retimes: int = 3  # fast line: tries of the vector re-timing (`_vector_timed`; 0: none)
    descents: int = 8  # fast line: compass sweeps of its velocities under the vector model
    halvings: int = 1  # fast line: rounds of the vector model with long segments halved
    # fast line: wall seconds from its start by which the polish (the dropped stops, the vector
    # model: they only shorten a verified line) must be done; a stage is begun only where it is
    # expected to end by then: a re-solve in flight under the replan's wait is flown if made
    # in time
    polish_limit_s: float = math.inf
    # fast line: where it keeps below a speed (`planners.motion.racing_sensing.SpeedZone`: the
    # sensing zones of gates not yet seen, so a re-solve can still reach their true pose)
    speed_zones: tuple = ()
    # fast line: (gate id, x, y, z) points an earlier line passed on its way to that gate (its
    # repairs' windows): a re-solve in flight starts with them, not with the repairs again
    anchors: tuple = ()
    # fast line: where the plan's spline flies through a gate's opening on the way to another
    # gate (lsy level 2: back through gate 3 to gate 4), a window in that opening
    openings: bool = False
    # refine (CasADi / IPOPT)
    rounds: int = 12  # halfspace re-linearisations at most
    improvement: float = 1e-2  # relative lap gain under which the rounds stop
    reach: float = 1.5  # m: parts nearer a node than this get a halfspace for it
    trust: float = 0.6  # m: how far a node may move in one round (per axis)
    tail_weight: float = 0.05  # weight of the braking tail after the last gate
    smoothing: float = 1e-3  # weight of the input's energy (s per unit of (u/u_max)^2 s)
    max_iter: int = 1500  # IPOPT iterations per round
    tol: float = 1e-5  # IPOPT's optimality tolerance (the lap is in seconds)
    acceptable_tol: float = 1e-3

    def jerk_limit(self, a_max: float) -> float:
        return self.jerk_max if self.jerk_max is not None else self.jerk_per_acc * a_max


@dataclass(frozen=True)
class RacingInfo:
    """What the optimiser did: the record the trajectory JSON, the reports and the service
    carry. `bound` is a true lower bound of the lap only when `bound_kind` says "bound";
    "reference" is a point-mass optimum that is not proven below every lap."""

    method: str
    status: str
    iterations: int
    solve_time_s: float  # wall clock of the solves
    solve_cpu_s: float  # their CPU time in this process (what a shared machine does not inflate)
    rounds: int
    repairs: int
    nodes: int
    lap_s: float
    point_mass_lap_s: float | None = None
    point_mass_status: str = ""
    point_mass_solve_cpu_s: float | None = None
    ratio: float | None = None  # lap / bound (or reference)
    jerk_max: float | None = None
    initial_guess: str = "spline"
    total_time_s: float | None = None
    total_cpu_s: float | None = None
    solver: str = "compiled point mass"  # or "casadi/ipopt" (--refine)
    fallback: str = ""  # why the spline was flown instead ("" when the line was)
    fallback_reason: str = ""
    bound: float | None = None
    bound_kind: str = ""  # "bound" (proven <= every lap) or "reference"
    filter_s: float | None = None  # tau of the shaping window
    waypoints: int | None = None  # crossings and added waypoints of the fast line

    def to_dict(self) -> dict:
        return {
            k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in asdict(self).items()
        }
