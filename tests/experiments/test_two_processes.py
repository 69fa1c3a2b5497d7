"""`gateplan plan` in two separate processes gives the same waypoints: under an iteration
budget for every planner, and under our planner's convergence default (moved from
tests/planners/, whose tests use the library alone)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from experiments.tracks import shipped_tracks
from planners.registry import available_planner_names

TRACKS = shipped_tracks()
FOREST = next(p for p in TRACKS if p.endswith("forest.toml"))


def _track() -> str:
    # a track with poles between the gates, so the legs are not straight lines
    return next(p for p in TRACKS if p.endswith("low-loop.toml"))


def _plan_cmd(track: str, out) -> list[str]:
    return [
        sys.executable,
        "-m",
        "experiments.cli",
        "plan",
        track,
        "--planner",
        "biased-rrtstar",
        "--seed",
        "3",
        "--out",
        str(out),
    ]


@pytest.mark.integration
def test_convergence_default_is_the_same_in_two_processes(tmp_path):
    outs = [tmp_path / f"run{i}.json" for i in range(2)]
    procs = [
        subprocess.Popen(
            _plan_cmd(FOREST, o), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        for o in outs
    ]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
    a, b = (json.loads(o.read_text()) for o in outs)
    assert a["budget"] == {"iterations": None, "time_limit": None}
    assert a["waypoints"] == b["waypoints"]
    assert [leg["iterations"] for leg in a["legs"]] == [leg["iterations"] for leg in b["legs"]]


@pytest.mark.parametrize("planner", available_planner_names())
def test_two_processes_same_waypoints(planner, tmp_path):
    outs = [tmp_path / f"run{i}.json" for i in range(2)]
    cmd = [
        sys.executable,
        "-m",
        "experiments.cli",
        "plan",
        _track(),
        "--planner",
        planner,
        "--seed",
        "5",
        "--iterations",
        "800",
    ]
    procs = [
        subprocess.Popen(
            cmd + ["--out", str(o)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        )
        for o in outs
    ]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode in (0, 3), err
    a, b = (json.loads(o.read_text()) for o in outs)
    assert a["waypoints"] == b["waypoints"]
    assert [leg["waypoints"] for leg in a["legs"]] == [leg["waypoints"] for leg in b["legs"]]
    assert [leg["iterations"] for leg in a["legs"]] == [leg["iterations"] for leg in b["legs"]]
    assert len(a["waypoints"]) >= 2
