"""A sweep with `fly = true`: the flight columns are fly_plan's figures for the same plan."""

from __future__ import annotations

import sqlite3

import pandas as pd
import pytest

from collision import World
from experiments.cli import main
from experiments.flight import fly_plan
from experiments.flight.settings import FlightSettings
from experiments.tracks import default_track_path, load_track
from planners.problem import Budget
from planners.race import plan_race

TRACK = default_track_path()


def test_flown_runs_carry_flight_metrics(tmp_path):
    cfg = tmp_path / "fly.toml"
    cfg.write_text(f"""
[bench]
tracks = ["{TRACK}"]
seeds = [2]
iterations = 200
fly = true

[[planners]]
name = "ompl-rrtconnect"

[flight]
v_max = 1.5
""")
    out = tmp_path / "out"
    assert main(["bench", str(cfg), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    row = pd.read_parquet(out / "runs.parquet").iloc[0]
    track = load_track(TRACK)
    world = World.from_track(track)
    plan = plan_race(track, "ompl-rrtconnect", {}, 2, Budget(iterations=200), world=world)
    flight = fly_plan(plan, world, FlightSettings(v_max=1.5))
    assert bool(row["flown"]) and bool(row["flight_success"]) == bool(flight.success)
    assert row["lap_time_s"] == pytest.approx(flight.lap_time_s, rel=1e-9)
    assert row["max_tracking_error_m"] == pytest.approx(flight.max_tracking_error_m, rel=1e-9)
    assert row["min_clearance_m"] == pytest.approx(flight.min_clearance_m, rel=1e-9)
    assert (out / "plots" / "flight_aer1217.png").exists()
    assert "lap time s" in (out / "report.md").read_text()
    con = sqlite3.connect(out / "ompl.db")
    (lap,) = con.execute(
        "SELECT r.lap_time FROM runs r JOIN experiments e ON "
        "r.experimentid = e.id WHERE e.name = 'aer1217.race'"
    ).fetchone()
    assert lap == pytest.approx(flight.lap_time_s, rel=1e-12)
