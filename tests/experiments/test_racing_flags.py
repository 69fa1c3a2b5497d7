"""`--refine` and `--hover S` reach the settings; a wrong value is one line naming the flag."""

from __future__ import annotations

import argparse

import pytest

from experiments.cli.options import add_flight_arguments, add_plan_arguments, settings_from
from planners.errors import ConfigError


def _parse(argv: list[str]):
    ap = argparse.ArgumentParser()
    add_plan_arguments(ap)
    add_flight_arguments(ap)
    return settings_from(ap.parse_args(argv))


def test_refine_and_hover_flags():
    s = _parse(["--trajectory", "time-optimal", "--refine", "--hover", "1.5"])
    assert s.flight.method == "time-optimal" and s.flight.refine is True
    assert s.flight.hover_s == 1.5 and s.flight.trajectory.refine is True
    d = _parse([])
    assert d.flight.refine is False and d.flight.hover_s == 0.0


def test_a_negative_hover_is_one_line_naming_the_flag():
    with pytest.raises(ConfigError) as e:
        _parse(["--hover", "-1"])
    assert len(e.value.lines) == 1 and "--hover" in e.value.lines[0]


def test_jerk_max_flag_reaches_the_settings_and_is_checked():
    s = _parse(["--trajectory", "time-optimal", "--jerk-max", "40"])
    assert s.flight.jerk_max == 40.0 and s.flight.trajectory.jerk_max == 40.0
    assert _parse([]).flight.jerk_max is None  # the line's own default: 10 x a_max
    with pytest.raises(ConfigError) as e:
        _parse(["--jerk-max", "0"])
    assert len(e.value.lines) == 1 and "--jerk-max" in e.value.lines[0]
