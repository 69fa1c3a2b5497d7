"""The command line over the planners: `gateplan plan` and `gateplan planners`, config files,
and the exit codes of the library's errors (moved from tests/planners/, which test the
library alone)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from collision.parts import track_parts
from experiments.cli import exit_code
from experiments.cli import main as cli
from experiments.settings import read_run_config as read_config
from experiments.tracks import default_track_path
from planners.errors import InputError
from planners.motion.trajectory import TrajectoryError, fit_trajectory
from planners.registry import UnknownPlanner, get_planner


def test_an_unknown_planner_exits_2():
    with pytest.raises(UnknownPlanner) as e:
        get_planner("rrt-magic")
    assert exit_code(e.value) == 2


def test_a_trajectory_error_exits_4(track, world):
    pole = [p for p in track_parts(track) if p.name == "pole 2"][0]
    x, y = pole.xy
    wp = np.array([[x - 0.6, y, 0.8], [x + 0.6, y, 0.8]])
    with pytest.raises(TrajectoryError) as err:
        fit_trajectory(wp, [], world)
    assert exit_code(err.value) == 4


def test_cli_plan_json_and_exit_codes(tmp_path, capsys):
    out = tmp_path / "plan.json"
    png = tmp_path / "plan.png"
    rc = cli(
        [
            "plan",
            "--planner",
            "ompl-rrtconnect",
            "--iterations",
            "500",
            "--out",
            str(out),
            "--plot",
            str(png),
            "--plot-tree",
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    for key in ("track", "planner", "seed", "waypoints", "length", "legs"):
        assert key in data
    for key in (
        "from",
        "to",
        "solved",
        "length",
        "time_s",
        "first_solution_s",
        "iterations",
        "collision_checks",
        "waypoints",
    ):
        assert key in data["legs"][0]
    assert png.stat().st_size > 10_000
    assert cli(["plan", "--planner", "nope"]) == 2
    assert "valid planners" in capsys.readouterr().err

    # a goal inside a pole is a bad track: refused before planning, the problem named
    bad = tmp_path / "pole.toml"
    text = (
        open(default_track_path()).read().replace("pos = [-0.5, 2.0, 1.0]", "pos = [1.5, 0.0, 0.5]")
    )
    bad.write_text(text)
    assert cli(["plan", str(bad), "--planner", "biased-rrtstar", "--out", str(out)]) == 2
    assert "goal.pos" in capsys.readouterr().err
    # a good track with too small a budget: exit 3, the JSON still written, unsolved legs marked
    out3 = tmp_path / "unsolved.json"
    forest = default_track_path().replace("aer1217.toml", "forest.toml")
    assert (
        cli(
            ["plan", forest, "--planner", "biased-rrtstar", "--iterations", "3", "--out", str(out3)]
        )
        == 3
    )
    data3 = json.loads(out3.read_text())
    assert data3["solved"] is False
    assert any(leg["solved"] is False for leg in data3["legs"])


def test_cli_planners_lists_parameters(capsys):
    assert cli(["planners"]) == 0
    text = capsys.readouterr().out
    assert "biased-rrtstar" in text and "goal_bias=0.1" in text and "ompl-bitstar" in text


def test_config_file_picks_planner_and_overrides(tmp_path, track):
    cfg = tmp_path / "c.toml"
    cfg.write_text(
        '[planner]\nname = "biased-rrtstar"\nrange = 0.3\ninformed = true\n'
        "[plan]\nseed = 4\niterations = 300\n"
    )
    c = read_config(str(cfg))
    assert c.planner.name == "biased-rrtstar"
    assert c.planner.params == {"range": 0.3, "informed": True}
    out = tmp_path / "p.json"
    assert cli(["plan", "--config", str(cfg), "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["planner"] == "biased-rrtstar" and data["seed"] == 4
    assert data["params"]["range"] == 0.3 and data["legs"][0]["iterations"] <= 300


@pytest.mark.parametrize(
    "text, where",
    [
        ('[planner]\nname = "biased-rrtstar"\nrnage = 0.3\n', "rnage"),
        ('[planner]\nname = "nope"\n', "planner.name"),
        ('[planner]\nname = "ompl-rrtstar"\nrange = "far"\n', "range"),
        ("[plan]\nseeed = 1\n", "plan.seeed"),
        ('[planer]\nname = "ompl-rrtstar"\n', "planer"),
        ("[planner\nname = 1\n", "syntax"),
    ],
)
def test_bad_config_is_one_line_naming_file_and_key(tmp_path, text, where, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    with pytest.raises(InputError) as e:
        read_config(str(cfg))
    assert len(e.value.lines) == 1 and str(cfg) in e.value.lines[0] and where in e.value.lines[0]
    assert cli(["plan", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
