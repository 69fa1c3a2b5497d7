"""`[bench] trajectory` is a sweep axis: the same plan flown on the spline and on the racing
line, with the line's point-mass bound, lap ratio and solve time in the runs table and the
report (issue 12's "one setting", through the sweep)."""

from __future__ import annotations

import math

import pandas as pd

from experiments.cli import main
from experiments.tracks import default_track_path


def _config(tmp_path, extra: str):
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'[bench]\ntracks = ["{default_track_path()}"]\nseeds = [0]\n'
        f'iterations = 300\n{extra}\n[[planners]]\nname = "biased-rrtstar"\n'
    )
    return path


def test_spline_and_racing_line_are_one_sweep_axis(tmp_path):
    # from the hover point: from the ground the compiled line falls back on aer1217 today
    cfg = _config(tmp_path, 'fly = true\ntrajectory = ["spline", "time-optimal"]')
    cfg.write_text(cfg.read_text() + "[flight]\nfrom_ground = false\n")
    out = tmp_path / "out"
    assert main(["bench", str(cfg), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    runs = pd.read_parquet(out / "runs.parquet").set_index("trajectory")
    assert sorted(runs.index) == ["spline", "time-optimal"]
    line, spline = runs.loc["time-optimal"], runs.loc["spline"]
    assert line["success"] and spline["success"]
    assert line["trajectory_made"] == "time-optimal" and not line["trajectory_fallback"]
    assert line["length"] == spline["length"]  # one plan, two ways to fly it
    assert line["lap_time_s"] < spline["lap_time_s"]
    assert line["point_mass_lap_s"] <= line["lap_time_s"] <= 1.15 * line["point_mass_lap_s"]
    assert math.isclose(
        line["lap_ratio"], line["lap_time_s"] / line["point_mass_lap_s"], rel_tol=0.05
    )
    assert math.isnan(spline["point_mass_lap_s"])
    report = (out / "report.md").read_text()
    assert "Trajectory methods" in report and "point-mass bound s" in report


def test_trajectory_axis_without_flights_is_one_line(tmp_path, capsys):
    cfg = _config(tmp_path, 'trajectory = ["spline", "time-optimal"]')
    assert main(["bench", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fly = true" in err[0] and "sweep.toml" in err[0], err


def test_unknown_trajectory_method_is_one_line(tmp_path, capsys):
    cfg = _config(tmp_path, 'fly = true\ntrajectory = "fastest"')
    assert main(["bench", str(cfg), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "bench.trajectory" in err[0], err
