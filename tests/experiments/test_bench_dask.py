"""The Dask executor on a LocalCluster gives the same rows as the local executor."""

from __future__ import annotations

import pandas as pd

from experiments.bench.worker import TIMING_COLUMNS
from experiments.cli import main
from experiments.tracks import default_track_path

TRACK = default_track_path()
PLUGIN = "tests.experiments.plugin_planners"


def test_dask_and_local_executors_give_the_same_rows(tmp_path):
    cfg = tmp_path / "sweep.toml"
    cfg.write_text(f"""
[bench]
tracks = ["{TRACK}"]
seeds = [5, 6]
iterations = 120
plugins = ["{PLUGIN}"]

[[planners]]
name = "ompl-rrtstar"

[[planners]]
name = "ompl-rrtconnect"

[[planners]]
name = "test-abort"
""")
    frames = {}
    for executor in ("local", "dask"):
        out = tmp_path / executor
        assert (
            main(
                [
                    "bench",
                    str(cfg),
                    "--out",
                    str(out),
                    "--workers",
                    "2",
                    "--executor",
                    executor,
                    "--no-progress",
                ]
            )
            == 0
        )
        runs = pd.read_parquet(out / "runs.parquet")
        legs = pd.read_parquet(out / "legs.parquet")
        frames[executor] = (
            runs.drop(columns=[c for c in TIMING_COLUMNS if c in runs]),
            legs.drop(columns=[c for c in TIMING_COLUMNS if c in legs]),
        )
    (lr, ll), (dr, dl) = frames["local"], frames["dask"]
    assert len(lr) == 6 and (lr["status"] == "ok").sum() == 4
    assert (
        lr["failure"][lr["planner"] == "test-abort"]
        .str.startswith("crashed: killed by SIGABRT")
        .all()
    )
    pd.testing.assert_frame_equal(lr, dr)
    pd.testing.assert_frame_equal(ll, dl)
