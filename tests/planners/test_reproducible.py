"""Same track, planner, parameters and seed under an iteration budget: identical waypoints in
two separate processes."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from experiments.tracks import shipped_tracks
from planners.registry import available_planner_names


def _track() -> str:
    # a track with poles between the gates, so the legs are not straight lines
    return next(p for p in shipped_tracks() if p.endswith("low-loop.toml"))


@pytest.mark.parametrize("planner", available_planner_names())
def test_two_processes_same_waypoints(planner, tmp_path):
    outs = [tmp_path / f"run{i}.json" for i in range(2)]
    cmd = [sys.executable, "-m", "experiments.cli", "plan", _track(), "--planner", planner,
           "--seed", "5", "--iterations", "800"]
    procs = [subprocess.Popen(cmd + ["--out", str(o)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for o in outs]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode in (0, 3), err
    a, b = (json.loads(o.read_text()) for o in outs)
    assert a["waypoints"] == b["waypoints"]
    assert [leg["waypoints"] for leg in a["legs"]] == [leg["waypoints"] for leg in b["legs"]]
    assert [leg["iterations"] for leg in a["legs"]] == [leg["iterations"] for leg in b["legs"]]
    assert len(a["waypoints"]) >= 2
