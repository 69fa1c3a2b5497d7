"""The racing line re-solved in flight (`planners.replan.replan_rest`, time-optimal): on the
replan world's margins, from the reference's state, and dropped at the replan's deadline."""

from __future__ import annotations

import time

import numpy as np
import pytest

from collision.world import World
from experiments.tracks import load_track
from experiments.trials import true_track
from planners.motion.racing_ground import lsy_plan
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race
from planners.replan import replan_rest
from planners.settings import PlanSettings

LINE = TrajectorySettings(method="time-optimal")
PLAN = PlanSettings(iterations=300)


@pytest.fixture(scope="module")
def flying():
    track = load_track("lsy-level2")
    nominal = track.nominal()
    world = World.from_track(nominal)
    plan = plan_race(nominal, "biased-rrtstar", {}, seed=0, budget=Budget(iterations=300))
    traj = build_trajectory(lsy_plan(plan, world), world)
    known = true_track(track, 0, 0)  # all seen: the true poses, the file's inflating margins
    assert known.margins.cover
    return known, World.from_track(known.nominal()), traj


def _replan(flying, t: float, **kw):
    known, world, traj = flying
    next_gate = int(np.sum(np.asarray(traj.gate_times) <= t))
    return replan_rest(known, world, PLAN, LINE, traj, t, next_gate, 0, **kw)


def test_the_line_is_re_solved_from_the_state_in_flight(flying):
    res = _replan(flying, 3.5)  # between gates 2 and 3
    assert res.trajectory is not None and not res.failure
    # the openings shrink by the replan world's margins, not by the track's inflation (which
    # closes every lsy level 2 gate: the line was never made in flight)
    assert "inflation" not in res.line_fallback
    assert res.trajectory.method == "time-optimal", res.line_fallback
    assert res.line_cpu_s is not None and res.line_cpu_s > 0
    _, _, traj = flying
    (pos,), (vel,), _ = traj.states(3.5)
    (p0,), (v0,), _ = res.trajectory.states(0.0)
    # from the reference's state, within the line's shaping (it moves the line by <= 1.3 cm;
    # the replan's blend joins the rest)
    assert np.linalg.norm(p0 - pos) < 0.015 and np.linalg.norm(v0 - vel) < 0.2


def test_a_line_not_made_by_the_deadline_leaves_the_spline_and_comes_later(flying):
    """The spline flies at the deadline; the line, done after it, comes back as `later` (from
    the same start, faster than the spline) with the moment it was done."""
    before = time.perf_counter()
    res = _replan(flying, 3.5, line_wait_s=1e-9)
    assert res.trajectory is not None and res.trajectory.method == "spline"
    assert res.line_fallback.startswith("racing line (in flight): not made within")
    assert res.unwaited_s > 0
    assert res.later is not None and res.later.method == "time-optimal"
    assert res.later.lap_duration < res.trajectory.lap_duration
    assert before < res.later_at <= time.perf_counter()
    (p0,), _, _ = res.later.states(0.0)
    (q0,), _, _ = res.trajectory.states(0.0)
    assert np.linalg.norm(p0 - q0) < 0.015
    assert _replan(flying, 3.5).later is None  # no deadline: nothing comes later


def test_a_line_running_out_past_the_last_gate_stops_at_the_run_outs_end(flying):
    """On lsy's clock the replanned path runs out past the last gate (a free way down at its
    end); the line stops there, not where its free end would brake to rest (measured: just
    past a slow last gate, over its stand, and the replan took the spline)."""
    from planners.replan import InFlight, _lands_on_a_part

    known, world, _ = flying
    res = _replan(flying, 3.5, flight=InFlight(run_out=True))
    assert res.trajectory is not None and res.trajectory.method == "time-optimal"
    last = known.gate(known.order[-1])
    end = np.asarray(res.trajectory.end)
    assert np.linalg.norm(end[:2] - np.asarray(last.center)[:2]) > 1.0
    (v_end,), _ = res.trajectory.states(res.trajectory.duration)[1:]
    assert np.linalg.norm(v_end) < 1e-6
    assert not _lands_on_a_part(res.trajectory, world)


def test_a_polish_stage_is_begun_only_where_it_is_expected_to_end_by_the_deadline(
    flying, monkeypatch
):
    """Under the replan's wait the verified line is polished (the vector model after the
    dropped stops) only where a stage's expected cost (a share of the verified line's wall
    time) still ends by the deadline: a roomy wait polishes as no wait does; a stage expected
    to overrun it is left out, and the line is the one made without that stage."""
    from planners.motion import racing_line
    from planners.motion.racing_types import RacingOptions

    free = _replan(flying, 3.5).trajectory
    roomy = _replan(flying, 3.5, line_wait_s=10.0).trajectory
    assert free.method == roomy.method == "time-optimal"
    assert roomy.lap_duration == free.lap_duration
    plain = _replan(flying, 3.5, racing=RacingOptions(retimes=0)).trajectory
    assert free.lap_duration < plain.lap_duration  # the vector model shortens this line
    monkeypatch.setattr(racing_line, "VECTOR_SHARE", 1e9)  # its stage would overrun 10 s
    monkeypatch.setattr(racing_line, "QUICK_SHARE", 1e9)  # and so would its first sweeps
    res = _replan(flying, 3.5, line_wait_s=10.0)
    late = res.trajectory
    assert late.method == "time-optimal"
    assert late.lap_duration == plain.lap_duration
    assert res.unwaited_s > 0 and res.later_at is not None


def test_where_the_vector_stage_does_not_fit_its_first_sweeps_fly_and_the_whole_polish_follows(
    flying, monkeypatch
):
    """The vector model takes the most off the lap for its time: where its stage would overrun
    the deadline, its first sweeps (`QUICK_DESCENTS`) fly if they fit, and where the dropped
    stops do not fit, the vector stage still may. What comes later is the line made without a
    deadline, every stage in order."""
    from planners.motion import racing_line
    from planners.motion.racing_types import RacingOptions

    every = RacingOptions().descents
    free = _replan(flying, 3.5).trajectory
    plain = _replan(flying, 3.5, racing=RacingOptions(retimes=0)).trajectory
    with monkeypatch.context() as m:
        m.setitem(racing_line.IN_FLIGHT, "halvings", 0)
        vectored = _replan(flying, 3.5).trajectory  # the stops dropped, the whole vector stage
    with monkeypatch.context() as m:
        m.setattr(racing_line, "VECTOR_SHARE", 1e9)
        res = _replan(flying, 3.5, line_wait_s=10.0)
        m.setattr(racing_line, "QUICK_DESCENTS", every)  # every sweep: those two stages' line
        assert _replan(flying, 3.5, line_wait_s=10.0).trajectory.lap_duration == (
            vectored.lap_duration
        )
    quick = res.trajectory
    assert quick.method == "time-optimal"
    assert plain.lap_duration > quick.lap_duration != vectored.lap_duration
    assert res.later is not None and res.later.lap_duration == free.lap_duration
    monkeypatch.setattr(racing_line, "UNSTOP_SHARE", 1e9)  # the stops are left in
    res = _replan(flying, 3.5, line_wait_s=10.0)
    assert res.trajectory.lap_duration < plain.lap_duration
    assert res.later is not None and res.later.lap_duration == free.lap_duration
