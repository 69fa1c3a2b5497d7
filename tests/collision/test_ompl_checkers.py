"""OMPL planning on the analytic checkers: every returned edge is free under FCL."""

from __future__ import annotations

import numpy as np
import pytest
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from collision import World
from collision.fcl_backend import FclWorld
from collision.gates import gate_passage
from collision.ompl_checkers import make_space_information


def _leg_ends(track) -> list[tuple[np.ndarray, np.ndarray]]:
    """(start, goal) of each race leg from the gates' own geometry: takeoff to the first gate's
    entry, each exit to the next entry, the last exit to the goal (as `planners.legs`)."""
    ends, current = [], np.asarray(track.takeoff_point, dtype=float)
    for gate_id in track.order:
        entry, exit_ = gate_passage(track.gate(gate_id), current)
        ends.append((current, entry))
        current = exit_
    if track.goal is not None:
        ends.append((current, np.asarray(track.goal, dtype=float)))
    return ends


def _plan(sp, planner_cls, start, goal, seconds_or_iters):
    pdef = ob.ProblemDefinition(sp.si)
    pdef.setStartAndGoalStates(sp.state(start), sp.state(goal))
    pdef.setOptimizationObjective(ob.PathLengthOptimizationObjective(sp.si))
    planner = planner_cls(sp.si)
    planner.setRange(0.5)
    planner.setProblemDefinition(pdef)
    planner.setup()
    count = [0]

    def stop() -> bool:
        count[0] += 1
        return count[0] > seconds_or_iters

    planner.solve(ob.PlannerTerminationCondition(stop))
    assert pdef.hasExactSolution()
    return np.array([sp.point(s) for s in pdef.getSolutionPath().getStates()])


@pytest.mark.parametrize("planner_cls", [og.RRTConnect, og.RRTstar], ids=["RRTConnect", "RRTstar"])
def test_planned_edges_are_free_under_fcl(track, planner_cls):
    ou.setLogLevel(ou.LOG_WARN)
    ou.RNG.setSeed(7)
    world = World.from_track(track)
    fcl_world = FclWorld.from_track(track)
    sp = make_space_information(world)
    edges = 0
    for start, goal in _leg_ends(track):
        calls_before = sp.validator.calls
        pts = _plan(sp, planner_cls, start, goal, 400)
        assert np.allclose(pts[0], start) and np.allclose(pts[-1], goal)
        assert sp.validator.calls > calls_before, "the exact motion validator was not called"
        assert not fcl_world.segments_collide(pts[:-1], pts[1:]).any()
        edges += len(pts) - 1
    assert edges >= len(_leg_ends(track))
    assert sp.validator.invalid > 0  # the track has obstacles the planner had to avoid


def test_motion_validator_is_exact_on_a_thin_bar(track):
    """A motion whose ends are free but which clips a bar is invalid, however short the clip."""
    world = World.from_track(track)
    sp = make_space_information(world)
    gate = track.gate(1)
    c = np.asarray(gate.center)
    # through the top bar's inflated box at its centre, from far on each side
    top = c + (gate.kind.opening / 2 + gate.kind.frame_width / 2) * np.array([0, 0, 1.0])
    a, b = top - 1.5 * gate.normal, top + 1.5 * gate.normal
    assert sp.si.isValid(sp.state(a)) and sp.si.isValid(sp.state(b))
    assert not sp.si.checkMotion(sp.state(a), sp.state(b))
    # through the opening's centre: free
    assert sp.si.checkMotion(sp.state(c - 0.3 * gate.normal), sp.state(c + 0.3 * gate.normal))
    assert sp.validator.calls == 2


def test_two_dimensional_space_lifts_to_altitude(track):
    world = World.from_track(track)
    gate = track.gate(1)
    c = np.asarray(gate.center)
    sp_gate = make_space_information(world, dims=2, altitude=c[2])
    sp_low = make_space_information(world, dims=2, altitude=0.2)  # below the opening
    a, b = c - 0.3 * gate.normal, c + 0.3 * gate.normal
    assert sp_gate.si.getStateDimension() == 2
    assert sp_gate.si.checkMotion(sp_gate.state(a), sp_gate.state(b))
    assert not sp_low.si.checkMotion(sp_low.state(a), sp_low.state(b))  # the support is there
    with pytest.raises(ValueError):
        make_space_information(world, dims=2, altitude=99.0)
