"""OMPL's geometric planners behind the one leg interface, all on the same exact checkers.

Every run: `ou.RNG.setSeed(seed)` first, then a fresh `SpaceInformation` with the analytic
validity checker and the exact motion validator (`collision.ompl_checkers`), a path-length
objective, the planner with our parameters, one `solve`, and the objects dropped on return.

What an *iteration* is for an OMPL planner: one evaluation of the termination condition by the
planner's own (calling) thread. The planners evaluate it once per pass of their main loop (for
RRT, RRT*, InformedRRT*, SORRT* exactly `numIterations()`; BIT* once per edge or vertex it
processes; FMT and PRM once per expansion / roadmap step), so counting those evaluations is a
budget that depends only on the seed and the planner's control flow, never on the clock. PRM's
helper thread, which polls the same condition, is not counted. The time limit, when given, is
checked in the same callback; whichever ends first stops the planner.

`simplify` shortens the returned path with `planners.shortcut`, the same compiled shortening
every planner gets (it replaces OMPL's PathSimplifier: one shortening for all keeps the
comparison about the planners, and it runs on the exact analytic checker in native code rather
than through a Python callback per motion).

Cost over time: the same callback samples the best cost (`bestCost()` where the planner has it,
else the length of the problem definition's current exact solution) whenever it changes, and
records it on a fixed schedule in iterations (`Schedule`: 64-127 rows evenly spaced over the
run, inf before a first solution), the same schedule as `biased-rrtstar`'s compiled loop.

PRM and PRM* search their roadmap for a path in a helper thread whose last answer depends on
timing; we ignore it and run Dijkstra ourselves on the final roadmap (`getPlannerData`). Their
own `constructRoadmap` switches between growing and expanding the roadmap by the clock (0.4 s
of growing, 0.2 s of expanding), so on a busy machine the same budget gave another roadmap; we
alternate the two phases ourselves by iterations (`ROADMAP_GROW` then `ROADMAP_EXPAND`), which
makes them reproducible under an iteration budget.

No budget at all (neither iterations nor a time limit): `DEFAULT_ITERATIONS` per leg.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from planners.params import GOAL_BIAS, RANGE, REWIRE_FACTOR, SIMPLIFY, Param
from planners.problem import DEFAULT_ITERATIONS, LegProblem, LegResult, path_length, unsolved
from planners.shortcut import shorten


@dataclass(frozen=True)
class OmplPlannerInfo:
    cls: str  # name in ompl.geometric
    description: str
    params: Mapping[str, Param]
    anytime: bool  # keeps improving after the first solution
    unavailable: str = ""  # why it must not run in this wheel, if so
    time_dependent: str = ""  # why equal seeds and budgets may differ, if they may


# our parameter name -> OMPL setter
_SETTERS = {
    "range": "setRange",
    "goal_bias": "setGoalBias",
    "rewire_factor": "setRewireFactor",
    "k_nearest": "setKNearest",
    "delay_cc": "setDelayCC",
    "samples_per_batch": "setSamplesPerBatch",
    "use_k_nearest": "setUseKNearest",
    "num_samples": "setNumSamples",
    "nearest_k": "setNearestK",
    "radius_multiplier": "setRadiusMultiplier",
    "max_nearest_neighbors": "setMaxNearestNeighbors",
    "border_fraction": "setBorderFraction",
}

_K_NEAREST = Param(True, "k-nearest instead of radius neighbourhoods")
_RRTSTAR = {
    "range": RANGE,
    "goal_bias": GOAL_BIAS,
    "rewire_factor": REWIRE_FACTOR,
    "k_nearest": _K_NEAREST,
}
_NUM_SAMPLES = Param(500, "samples of the batch", ge=2, le=10**6)
_NEAREST_K = Param(True, "k-nearest instead of a radius")


def _radius_multiplier(default: float) -> Param:
    return Param(default, "connection radius multiplier", gt=0, le=100)


OMPL_PLANNERS: dict[str, OmplPlannerInfo] = {
    "ompl-rrt": OmplPlannerInfo(
        "RRT",
        "OMPL RRT: one tree, first solution only",
        {"range": RANGE, "goal_bias": GOAL_BIAS},
        False,
    ),
    "ompl-rrtconnect": OmplPlannerInfo(
        "RRTConnect",
        "OMPL RRTConnect: two trees grown towards each other, first solution only",
        {"range": RANGE},
        False,
    ),
    "ompl-rrtstar": OmplPlannerInfo(
        "RRTstar",
        "OMPL RRT*: asymptotically optimal tree with choose-parent and rewire",
        dict(_RRTSTAR),
        True,
    ),
    "ompl-informedrrtstar": OmplPlannerInfo(
        "InformedRRTstar",
        "OMPL Informed RRT*: RRT* sampling the ellipse once solved",
        dict(_RRTSTAR),
        True,
    ),
    "ompl-sorrtstar": OmplPlannerInfo(
        "SORRTstar",
        "OMPL SORRT*: informed RRT* with samples ordered by heuristic cost",
        dict(_RRTSTAR),
        True,
    ),
    "ompl-bitstar": OmplPlannerInfo(
        "BITstar",
        "OMPL BIT*: batches of informed samples searched as an implicit graph",
        {
            "samples_per_batch": Param(100, "samples per batch", ge=1, le=10**6),
            "rewire_factor": REWIRE_FACTOR,
            "use_k_nearest": _K_NEAREST,
        },
        True,
    ),
    "ompl-fmt": OmplPlannerInfo(
        "FMT",
        "OMPL FMT*: fast marching tree over a fixed batch of samples",
        {
            "num_samples": _NUM_SAMPLES,
            "nearest_k": _NEAREST_K,
            "radius_multiplier": _radius_multiplier(1.1),
        },
        False,
    ),
    "ompl-bfmt": OmplPlannerInfo(
        "BFMT",
        "OMPL BFMT*: bidirectional fast marching tree",
        {
            "num_samples": _NUM_SAMPLES,
            "nearest_k": _NEAREST_K,
            "radius_multiplier": _radius_multiplier(1.0),
        },
        False,
    ),
    "ompl-prm": OmplPlannerInfo(
        "PRM",
        "OMPL PRM: probabilistic roadmap, k nearest connections",
        {"max_nearest_neighbors": Param(10, "roadmap neighbours per milestone", ge=1, le=10**4)},
        True,
    ),
    "ompl-prmstar": OmplPlannerInfo(
        "PRMstar",
        "OMPL PRM*: roadmap with the asymptotically optimal connection count",
        {},
        True,
    ),
    "ompl-kpiece1": OmplPlannerInfo(
        "KPIECE1",
        "OMPL KPIECE: grid-projection exploration, first solution only",
        {"range": RANGE, "goal_bias": GOAL_BIAS},
        False,
    ),
    "ompl-bkpiece1": OmplPlannerInfo(
        "BKPIECE1",
        "OMPL bidirectional KPIECE, first solution only",
        {"range": RANGE},
        False,
    ),
    "ompl-lbkpiece1": OmplPlannerInfo(
        "LBKPIECE1",
        "OMPL lazy bidirectional KPIECE, first solution only",
        {"range": RANGE},
        False,
    ),
    "ompl-aorrtc": OmplPlannerInfo(
        "AORRTC",
        "OMPL AORRTC: asymptotically optimal RRTConnect",
        {"range": RANGE},
        True,
        "in ompl 2.0.1 it segfaults on re-solve and on destruction without setup, and even "
        "with one setup and one solve it returns zero-length paths not joining start and goal",
    ),
}

COMMON_PARAMS: Mapping[str, Param] = {"simplify": SIMPLIFY}


SCHEDULE_ROWS = 64  # as planners.rrtstar_core.SCHEDULE_ROWS


class Schedule:
    """Progress rows every `stride` iterations; when 2 * SCHEDULE_ROWS are held every other row
    is dropped and the stride doubles, so a run of n >= 64 iterations keeps 64..127 rows."""

    def __init__(self) -> None:
        self.rows: list[tuple[float, int, float]] = []
        self.stride = 1

    def due(self, iteration: int) -> bool:
        return iteration % self.stride == 0

    def add(self, t: float, iteration: int, best: float, last: bool = False) -> None:
        self.rows.append((t, iteration, best))
        if not last and len(self.rows) == 2 * SCHEDULE_ROWS:
            self.stride *= 2
            self.rows = [r for r in self.rows if r[1] % self.stride == 0]


class _Termination:
    """The termination callback: counts main-thread evaluations, watches the clock, samples cost."""

    def __init__(self, planner, pdef, t0: float, iterations: int | None, time_limit: float | None):
        self.planner = planner
        self.pdef = pdef
        self.t0 = t0
        self.max_iterations = iterations
        self.deadline = t0 + time_limit if time_limit is not None else math.inf
        self.thread = threading.get_ident()
        self.iterations = 0
        self.best = math.inf
        self.first_solution_s = math.nan
        self.progress: list[tuple[float, int, float]] = []
        self.stopped = False
        self.has_best_cost = hasattr(planner, "bestCost")
        self.schedule = Schedule()
        self.schedule.add(0.0, 0, math.inf)

    def sample(self) -> None:
        if self.has_best_cost:
            cost = self.planner.bestCost().value()
        elif self.iterations % 8 == 0 and self.pdef.hasExactSolution():
            cost = self.pdef.getSolutionPath().length()
        else:
            return
        if math.isfinite(cost) and cost < self.best - 1e-12:
            now = time.perf_counter() - self.t0
            if not math.isfinite(self.best):
                self.first_solution_s = now
            self.best = cost
            self.progress.append((now, self.iterations, cost))

    def __call__(self) -> bool:
        if threading.get_ident() != self.thread:
            return self.stopped  # PRM's helper thread: follow the main thread, count nothing
        if self.stopped:
            return True
        self.iterations += 1
        self.sample()
        if self.schedule.due(self.iterations):
            self.schedule.add(time.perf_counter() - self.t0, self.iterations, self.best)
        if self.max_iterations is not None and self.iterations > self.max_iterations:
            self.stopped = True
        elif time.perf_counter() >= self.deadline:
            self.stopped = True
        return self.stopped

    def finish(self) -> None:
        """The last sample and the last iteration's row, once the planner has returned."""
        self.stopped = True
        self.sample()
        if self.schedule.rows[-1][1] != self.iterations:
            now = time.perf_counter() - self.t0
            self.schedule.add(now, self.iterations, self.best, last=True)

    def rows(self) -> tuple[tuple[float, int, float], ...]:
        """Every improvement and the schedule's rows, by iteration."""
        both = self.progress + self.schedule.rows
        return tuple(sorted(both, key=lambda r: (r[1], r[0])))


ROADMAP_GROW = 200  # iterations of growing the roadmap (new milestones) ...
ROADMAP_EXPAND = 100  # ... then of expanding it (random bounces from hard milestones): OMPL's 2:1


class _Phase:
    """A termination condition for one roadmap phase: the run's condition, or `n` iterations."""

    def __init__(self, term: _Termination, n: int) -> None:
        self.term, self.left = term, n

    def __call__(self) -> bool:
        if threading.get_ident() != self.term.thread:
            return self.term.stopped
        if self.term():
            return True
        self.left -= 1
        return self.left < 0


def _build_roadmap(planner, term: _Termination) -> None:
    """PRM's constructRoadmap with the grow/expand switch counted in iterations, not seconds."""
    from ompl import base as ob

    grow = True
    while not term.stopped:
        if grow:
            planner.growRoadmapPtc(ob.PlannerTerminationCondition(_Phase(term, ROADMAP_GROW)))
        else:
            planner.expandRoadmapPtc(ob.PlannerTerminationCondition(_Phase(term, ROADMAP_EXPAND)))
        grow = not grow


def _roadmap_path(
    sp, planner, world, start_pt: np.ndarray, goal_pt: np.ndarray, k: int
) -> tuple[np.ndarray | None, int]:
    """Shortest start-goal path on the final roadmap (Dijkstra, deterministic).

    The roadmap was built by `constructRoadmap` without the query states, so start and goal are
    joined to their k nearest milestones (and to each other) through free straight edges, as
    PRM's own query does. Returns (path or None, roadmap vertex count).
    """
    from ompl import base as ob
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import dijkstra

    data = ob.PlannerData(sp.si)
    planner.getPlannerData(data)
    n = data.numVertices()
    pts = np.array([sp.point(data.getVertex(i).getState()) for i in range(n)]).reshape(-1, 3)
    rows, cols = [], []
    for i in range(n):
        for j in data.getEdges(i):
            rows.append(i)
            cols.append(int(j))
    s, g = n, n + 1
    allpts = np.vstack([pts, start_pt[None, :], goal_pt[None, :]])
    for q, qpt in ((s, start_pt), (g, goal_pt)):
        if n == 0:
            break
        near = np.argsort(np.linalg.norm(pts - qpt, axis=1), kind="stable")[:k]
        free = ~world.segments_collide(np.broadcast_to(qpt, (len(near), 3)), pts[near])
        for j in near[free]:
            rows.append(q)
            cols.append(int(j))
    if not world.segment_collides(start_pt, goal_pt):
        rows.append(s)
        cols.append(g)
    if not rows:
        return None, n
    rows_a, cols_a = np.array(rows), np.array(cols)
    w = np.linalg.norm(allpts[rows_a] - allpts[cols_a], axis=1) + 1e-12
    graph = csr_matrix((w, (rows_a, cols_a)), shape=(n + 2, n + 2))
    dist, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return None, n
    chain = [g]
    while chain[-1] != s:
        chain.append(int(pred[chain[-1]]))
    return allpts[chain[::-1]], n


def _path_points(sp, path) -> np.ndarray:
    return np.array([sp.point(s) for s in path.getStates()], dtype=float).reshape(-1, 3)


def solve_ompl(info: OmplPlannerInfo, problem: LegProblem, params: Mapping[str, Any]) -> LegResult:
    """Plan one leg with the OMPL planner `info.cls`; see the module docstring for budgets."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    from collision.ompl_checkers import make_space_information

    t0 = time.perf_counter()
    ou.setLogLevel(ou.LOG_NONE)  # re-seeding in one process works but logs an error
    ou.RNG.setSeed(int(problem.seed) % (2**31 - 1) or 1)
    ou.setLogLevel(ou.LOG_WARN)
    world = problem.world
    checks0 = world.segment_checks
    sp = make_space_information(world, problem.dims, problem.altitude)
    for label, pt in (("start", problem.leg.start), ("goal", problem.leg.goal)):
        if world.point_collides(problem.lift(np.asarray(pt, dtype=float)[: problem.dims])):
            return unsolved(
                time.perf_counter() - t0,
                0,
                world.segment_checks - checks0,
                0,
                f"{label} {np.round(pt, 3).tolist()} is in collision",
            )
    start_pt = problem.lift(np.asarray(problem.leg.start)[: problem.dims])
    goal_pt = problem.lift(np.asarray(problem.leg.goal)[: problem.dims])
    pdef = ob.ProblemDefinition(sp.si)
    pdef.setStartAndGoalStates(sp.state(start_pt), sp.state(goal_pt))
    objective = ob.PathLengthOptimizationObjective(sp.si)
    # Satisfied by the straight segment only: the planner stops there, as ours does. Without it
    # SORRT* hangs inside its informed sampler once the informed set has collapsed to a line.
    c_min = float(np.linalg.norm(goal_pt - start_pt))
    objective.setCostThreshold(ob.Cost(c_min * (1 + 1e-9)))
    pdef.setOptimizationObjective(objective)
    planner = getattr(og, info.cls)(sp.si)
    for key, value in params.items():
        if key in _SETTERS:
            getattr(planner, _SETTERS[key])(value)
    planner.setProblemDefinition(pdef)
    planner.setup()
    iterations, time_limit = problem.budget.iterations, problem.budget.time_limit
    if problem.budget.unbudgeted:
        iterations = DEFAULT_ITERATIONS  # no rule of their own: today's default
    term = _Termination(planner, pdef, t0, iterations, time_limit)
    roadmap = info.cls in ("PRM", "PRMstar")
    if roadmap:
        # PRM::solve polls the condition from a helper thread and joins it while holding the
        # GIL (a deadlock with a Python condition); build the roadmap in this thread instead.
        _build_roadmap(planner, term)
    else:
        planner.solve(ob.PlannerTerminationCondition(term))
    term.finish()

    if roadmap:
        n_rm = max(planner.milestoneCount(), 1)
        k = int(params.get("max_nearest_neighbors", 0)) or int(
            math.ceil(math.e * (1 + 1 / problem.dims) * math.log(n_rm + 1))
        )
        pts, _ = _roadmap_path(sp, planner, world, start_pt, goal_pt, k)
    elif pdef.hasExactSolution():
        path = pdef.getSolutionPath()
        pts = _path_points(sp, path)
    else:
        pts = None
    if pts is not None and params.get("simplify", False):
        pts = shorten(pts, world, problem.seed)  # the same shortening as every planner
    checks = world.segment_checks - checks0
    # BIT*'s getPlannerData leaks its space through nanobind in 2.0.1: its node count is not
    # reported (0) rather than risk that.
    nodes = 0
    if info.cls != "BITstar":
        data = ob.PlannerData(sp.si)
        planner.getPlannerData(data)
        nodes = data.numVertices()
        del data
    elapsed = time.perf_counter() - t0
    # Break the cycle planner -> stored termination condition -> callback -> planner, which the
    # garbage collector cannot see through C++ (nanobind would report leaked instances).
    term.planner = term.pdef = None
    planner.clear()  # BIT* keeps its graph (and through it the space) alive otherwise
    del planner, pdef
    if pts is None or len(pts) < 2:
        return unsolved(elapsed, term.iterations, checks, nodes, "no exact solution", term.rows())
    if not (np.allclose(pts[0], start_pt, atol=1e-9) and np.allclose(pts[-1], goal_pt, atol=1e-9)):
        return unsolved(
            elapsed,
            term.iterations,
            checks,
            nodes,
            "returned path does not join start and goal",
            term.rows(),
        )
    bad = world.segments_collide(pts[:-1], pts[1:])
    world.segment_checks -= len(pts) - 1  # the verification is ours, not the planner's
    if bad.any():
        return unsolved(
            elapsed,
            term.iterations,
            checks,
            nodes,
            f"returned path has {int(bad.sum())} colliding edge(s)",
            term.rows(),
        )
    length = path_length(pts)
    first = term.first_solution_s if math.isfinite(term.first_solution_s) else elapsed
    progress = list(term.rows())
    if not progress or abs(progress[-1][2] - length) > 1e-9:
        progress.append((elapsed, term.iterations, length))
    return LegResult(
        pts, True, length, elapsed, first, term.iterations, checks, nodes, tuple(progress)
    )
