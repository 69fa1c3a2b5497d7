"""A small sweep end to end: tables, OMPL logs and database, report; rows equal plan_race's."""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from experiments.bench.ompl_log import experiment_name, progress_left_out, token
from experiments.bench.storage import LEG_COLUMNS, RUN_COLUMNS
from experiments.cli import main
from experiments.tracks import default_track_path, load_track
from planners.problem import Budget
from planners.race import plan_race

TRACK = default_track_path()
ITER = 150
PLANNERS = [
    ("star", "ompl-rrtstar", {"goal_bias": 0.2}),
    ("ompl-rrtconnect", "ompl-rrtconnect", {}),
]
SEEDS = [3, 4]


def config_text() -> str:
    blocks = []
    for label, name, params in PLANNERS:
        lines = [f'label = "{label}"', f'name = "{name}"'] + [
            f"{k} = {v}" for k, v in params.items()
        ]
        blocks.append("[[planners]]\n" + "\n".join(lines))
    return (
        f'[bench]\ntracks = ["{TRACK}"]\nseeds = {SEEDS}\niterations = {ITER}\n\n'
        + "\n\n".join(blocks)
        + "\n"
    )


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sweep")
    cfg = tmp / "small.toml"
    cfg.write_text(config_text())
    out = tmp / "out"
    assert main(["bench", str(cfg), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out


def test_tables_have_one_row_per_run_and_leg(sweep):
    runs = pd.read_parquet(sweep / "runs.parquet")
    legs = pd.read_parquet(sweep / "legs.parquet")
    progress = pd.read_parquet(sweep / "progress.parquet")
    assert list(runs.columns) == RUN_COLUMNS and list(legs.columns) == LEG_COLUMNS
    assert len(runs) == len(PLANNERS) * len(SEEDS) and runs["run_id"].is_unique
    assert (runs["status"] == "ok").all() and runs["solved"].all()
    n_legs = int(runs["legs"].iloc[0])
    assert len(legs) == len(runs) * n_legs
    assert not legs.duplicated(["run_id", "leg"]).any()
    assert len(progress) > 0 and set(progress["run_id"]) == set(runs["run_id"])
    csv = pd.read_csv(sweep / "runs.csv")
    assert list(csv["run_id"]) == list(runs["run_id"])
    assert np.allclose(csv["length"], runs["length"])
    assert json.loads(runs.loc[runs["label"] == "star", "params"].iloc[0]) == {"goal_bias": 0.2}


def test_rows_match_plan_race_for_the_same_inputs(sweep):
    runs = pd.read_parquet(sweep / "runs.parquet")
    legs = pd.read_parquet(sweep / "legs.parquet")
    track = load_track(TRACK)
    for label, name, params in PLANNERS:
        for seed in SEEDS:
            plan = plan_race(track, name, params, seed, Budget(iterations=ITER))
            row = runs[(runs["label"] == label) & (runs["seed"] == seed)].iloc[0]
            assert row["length"] == pytest.approx(plan.length, abs=0, rel=1e-12)
            assert np.array_equal(np.array(json.loads(row["waypoints"])), plan.waypoints)
            rl = legs[legs["run_id"] == row["run_id"]].sort_values("leg")
            for (_, lrow), res in zip(rl.iterrows(), plan.results, strict=True):
                assert lrow["iterations"] == res.iterations
                assert np.array_equal(
                    np.array(json.loads(lrow["waypoints"])).reshape(-1, 3), res.waypoints
                )


def test_ompl_database_has_every_experiment_planner_and_run(sweep):
    runs = pd.read_parquet(sweep / "runs.parquet")
    legs = pd.read_parquet(sweep / "legs.parquet")
    progress = pd.read_parquet(sweep / "progress.parquet")
    n_legs = int(runs["legs"].iloc[0])
    logs = sorted((sweep / "ompl").glob("*.log"))
    assert len(logs) == n_legs + 1  # one per leg experiment, one for the race
    con = sqlite3.connect(sweep / "ompl.db")
    tables = {r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    assert {"experiments", "plannerConfigs", "runs", "progress"} <= tables
    names = [r[0] for r in con.execute("SELECT name FROM experiments ORDER BY id")]
    assert names[-1] == "aer1217.race" and len(names) == n_legs + 1
    # a leg whose straight line is free is named trivial, and only such a leg
    assert names[0] == "aer1217.leg0.takeoff.to.gate-1.trivial"
    first_run = legs[legs["run_id"] == runs["run_id"].iloc[0]].sort_values("leg")
    assert [n.endswith(".trivial") for n in names[:-1]] == list(first_run["trivial"])
    assert first_run["trivial"].any() and not first_run["trivial"].all()
    configs = [r[0] for r in con.execute("SELECT name FROM plannerConfigs ORDER BY id")]
    assert configs == [label for label, _, _ in PLANNERS]
    assert con.execute("SELECT COUNT(*) FROM runs").fetchone()[0] == (n_legs + 1) * len(runs)
    # leg rows carry the planner's figures: compare the database with the legs table
    db = pd.read_sql_query(
        "SELECT e.name AS exp, p.name AS label, r.seed, r.solved, r.best_cost, r.iterations, "
        "r.time FROM runs r JOIN experiments e ON r.experimentid = e.id "
        "JOIN plannerConfigs p ON r.plannerid = p.id WHERE e.name LIKE '%.leg1.%'",
        con,
    )
    mine = legs[legs["leg"] == 1].sort_values(["label", "seed"])
    db = db.sort_values(["label", "seed"])
    assert list(db["seed"]) == list(mine["seed"]) and (db["solved"] == 1).all()
    assert np.allclose(db["best_cost"], mine["length"]) and list(db["iterations"]) == list(
        mine["iterations"]
    )
    # progress: every sample of every leg, keyed by run and time, but for the planner x leg
    # groups too sparse for Planner Arena's loess (listed beside the logs)
    left = {(d["experiment"], d["planner"]) for d in progress_left_out(sweep)}
    exp_of = {
        (r["run_id"], int(r["leg"])): token(
            experiment_name(r["track"], int(r["leg"]), r, bool(r["trivial"]))
        )
        for _, r in legs.iterrows()
    }
    kept = progress[
        [
            (exp_of[(rid, int(leg))], lab) not in left
            for rid, leg, lab in zip(
                progress["run_id"], progress["leg"], progress["label"], strict=True
            )
        ]
    ]
    assert con.execute("SELECT COUNT(*) FROM progress").fetchone()[0] == len(kept)
    leg0 = exp_of[(runs["run_id"].iloc[0], 0)]  # trivial: RRTConnect has one row per run there
    assert leg0 == "aer1217.leg0.takeoff.to.gate-1.trivial" and (leg0, "ompl-rrtconnect") in left
    cols = {r[1] for r in con.execute("PRAGMA table_info(progress)")}
    assert {"runid", "time", "iterations", "best_cost"} <= cols


def test_report_and_plots_are_written_and_rebuilt(sweep):
    md = (sweep / "report.md").read_text()
    for label, _, _ in PLANNERS:
        assert f"| {label} |" in md
    assert "solved %" in md and "first solution s" in md
    assert (sweep / "report.html").read_text().startswith("<!doctype html>")
    plots = {p.name for p in (sweep / "plots").glob("*.png")}
    for stem in ("summary", "cost", "paths"):
        assert f"{stem}_aer1217.png" in plots
    for p in (sweep / "plots").glob("*.png"):
        p.unlink()
    (sweep / "report.md").unlink()
    assert main(["report", str(sweep)]) == 0
    assert (sweep / "report.md").read_text() == md
    assert len(list((sweep / "plots").glob("*.png"))) == len(plots)


def test_a_second_sweep_into_the_same_folder_needs_resume(sweep, capsys):
    cfg = Path(sweep).parent / "small.toml"
    assert main(["bench", str(cfg), "--out", str(sweep), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "already holds results" in err and "--resume" in err
    assert main(["bench", str(cfg), "--out", str(sweep), "--resume", "--no-progress"]) == 0
    assert len(pd.read_parquet(sweep / "runs.parquet")) == len(PLANNERS) * len(SEEDS)


def test_resume_refuses_a_changed_config(sweep, capsys):
    cfg = Path(sweep).parent / "changed.toml"
    cfg.write_text(config_text().replace(f"iterations = {ITER}", f"iterations = {ITER + 1}"))
    assert main(["bench", str(cfg), "--out", str(sweep), "--resume", "--no-progress"]) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert line.startswith(f"gateplan bench: {cfg}: differs from the config the sweep in")


def test_rows_match_gateplan_plan(sweep, tmp_path):
    runs = pd.read_parquet(sweep / "runs.parquet")
    legs = pd.read_parquet(sweep / "legs.parquet")
    for seed in SEEDS:
        out = tmp_path / f"plan{seed}.json"
        rc = main(
            [
                "plan",
                TRACK,
                "--planner",
                "ompl-rrtconnect",
                "--seed",
                str(seed),
                "--iterations",
                str(ITER),
                "--out",
                str(out),
            ]
        )
        assert rc == 0
        data = json.loads(out.read_text())
        row = runs[(runs["label"] == "ompl-rrtconnect") & (runs["seed"] == seed)].iloc[0]
        assert row["length"] == pytest.approx(data["length"], rel=1e-12)
        assert json.loads(row["waypoints"]) == data["waypoints"]
        rl = legs[legs["run_id"] == row["run_id"]].sort_values("leg")
        assert [json.loads(w) for w in rl["waypoints"]] == [
            leg["waypoints"] for leg in data["legs"]
        ]
        assert list(rl["iterations"]) == [leg["iterations"] for leg in data["legs"]]
