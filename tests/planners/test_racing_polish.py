"""The verified racing line's polish: its long segments halved for the vector model (the same
line cut, then faster), and the windows that pin it slid under it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from collision.world import World
from planners.motion import racing_checks as rck
from planners.motion import racing_line as rl
from planners.motion import racing_point_mass as rpm
from planners.motion import racing_polish as rpol
from planners.motion import racing_shaping as rsh
from planners.motion import racing_windows as rwin
from planners.motion.settings import TrajectorySettings
from planners.motion.trajectory import build_trajectory
from planners.problem import Budget
from planners.race import plan_race
from tests.planners.test_racing_line import A_MAX, OPTIONS, V_MAX, pole_track


@pytest.fixture(scope="module")
def pole():
    track = pole_track()
    world = World.from_track(track)
    plan = plan_race(track, "biased-rrtstar", seed=1, budget=Budget(iterations=400), world=world)
    spline = build_trajectory(plan, world, TrajectorySettings(v_max=V_MAX, a_max=A_MAX))
    return plan, world, spline


def _spy(monkeypatch, module, name: str) -> list:
    """Calls of `name` (looked up in `module`) during a line: (args, result) each."""
    calls, real = [], getattr(module, name)

    def spy(*args, **kw):
        out = real(*args, **kw)
        calls.append((args, out))
        return out

    monkeypatch.setattr(module, name, spy)
    return calls


def test_a_halved_line_is_the_same_line_and_the_halving_makes_it_faster(pole, monkeypatch):
    plan, world, spline = pole
    calls = _spy(monkeypatch, rpol, "_halved")
    halved = rl.fast_line(plan, world, V_MAX, A_MAX, replace(OPTIONS, halvings=2), spline)
    (waypoints, line, *_), (split, cut) = calls[0]
    assert len(cut.T) > len(line.T) and sum(w.midway for w in split) == len(cut.T) - len(line.T)
    t = np.linspace(0.0, line.times[-1], 400)
    assert np.allclose(rsh.point_mass_poly(cut)(t), rsh.point_mass_poly(line)(t), atol=1e-9)
    assert np.allclose(cut.gate_times(), line.gate_times())
    whole = rl.fast_line(plan, world, V_MAX, A_MAX, replace(OPTIONS, halvings=0), spline)
    assert halved.traj.lap_duration < whole.traj.lap_duration - 1e-3
    assert len(halved.point_mass.P) > len(whole.point_mass.P)
    assert halved.passes == whole.passes  # the midpoints are no windows for a re-solve


def test_windows_that_pin_the_line_slide_under_it(pole, monkeypatch):
    """Corner windows narrowed to 2 cm pin the line at their edges: each is re-centred on
    the line's crossing and the re-solved line is verified and faster (on the box line)."""
    plan, world, spline = pole
    monkeypatch.setattr(rwin, "CORNER_WINDOW", 0.02)  # the plan's corners' windows
    calls = _spy(monkeypatch, rl, "_slid")
    rl.fast_line(plan, world, V_MAX, A_MAX, replace(OPTIONS, slides=1, halvings=0), spline)
    (waypoints, line, *_, checks, _keep), (after, slid, poly, shift) = calls[0]
    pinned = rpol._pinned(waypoints, line)
    assert pinned and slid is not line
    assert slid.gate_times()[-1] < line.gate_times()[-1]
    assert rck._clean(slid, rpm.filter_window(A_MAX, OPTIONS), checks) is not None
    for k in pinned:
        assert np.allclose(after[k].pos, line.P[k]) and after[k].half > waypoints[k].half
