"""The racing line flown in PyBullet and drawn (moved from tests/planners/test_racing_line.py,
whose fixtures it shares, since tests/planners/ test the library alone)."""

from __future__ import annotations

import json

import pytest

from tests.planners.test_racing_line import line, setup, spline  # noqa: F401 (fixtures)


def test_the_line_is_flown(setup, line):  # noqa: F811 (the imported fixtures)
    from experiments.flight import flight_to_dict, fly_trajectory
    from experiments.flight.settings import FlightSettings
    from planners.errors import ConfigError

    track, _, _ = setup
    with pytest.raises(ConfigError, match="method"):
        FlightSettings(method="fastest")
    result = fly_trajectory(line[0], track, FlightSettings(method="time-optimal"))
    assert result.success, result.failure
    optimiser = json.loads(json.dumps(flight_to_dict(result)))["trajectory"]["optimiser"]
    assert flight_to_dict(result)["trajectory"]["method"] == "time-optimal"
    assert optimiser["status"] == line[1].status
    assert result.lap_time_s < 1.15 * optimiser["lap_s"]
    # lsy's clock: from the first control step on the ground, takeoff and hover included
    s = result.settings
    assert s.hover_s == 0.0
    assert result.race_time_s == pytest.approx(s.takeoff_duration + s.hover_s + result.lap_time_s)
    assert flight_to_dict(result)["race_time_s"] == pytest.approx(result.race_time_s, abs=1e-6)
    from experiments.plots.race import method_label

    assert "racing line" in method_label(result)


def test_speed_plot_of_both_methods(spline, line, tmp_path):  # noqa: F811
    from experiments.plots.race import plot_speed_by_method

    out = plot_speed_by_method({"spline": spline, "time-optimal": line[0]}, tmp_path / "s.png")
    assert (tmp_path / "s.png").stat().st_size > 1000 and out.endswith("s.png")


def test_forest_with_the_race_default_budget_gets_the_line_not_the_spline():
    """`gateplan race forest --trajectory time-optimal`'s plan (the planner's own stopping rule)
    needs a dozen repairs in one round: each must land in its own segment (they fell back)."""
    from collision.world import World
    from experiments.flight import racing_options
    from experiments.tracks import load_track
    from planners.motion.settings import TrajectorySettings
    from planners.motion.trajectory import build_trajectory
    from planners.race import plan_race

    track = load_track("forest")
    world = World.from_track(track)
    plan = plan_race(track, world=world)
    limits = TrajectorySettings(v_max=4.0, a_max=8.0, method="time-optimal")
    traj = build_trajectory(plan, world, limits, racing=racing_options())
    assert traj.method == "time-optimal", (traj.info or {}).get("fallback")
    slow = build_trajectory(plan, world, TrajectorySettings(v_max=4.0, a_max=8.0))
    assert traj.lap_duration < 0.9 * slow.lap_duration
