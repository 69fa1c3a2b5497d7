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
