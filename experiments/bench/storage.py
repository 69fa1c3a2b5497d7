"""The output folder of a sweep: one small file per finished run, consolidated into tables.

A run's record is written to `runs.d/<run_id>.json` (temp file + rename) the moment it finishes,
so a killed sweep loses only the runs in flight and a resumed one sees exactly which are done.
`consolidate` turns the folder into `runs`, `legs` (Parquet + CSV) and `progress` (Parquet).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pandas as pd

from experiments.bench.spec import RunSpec, sweep_fingerprint
from experiments.bench.worker import write_json_atomic
from planners.errors import OutputError

RUN_COLUMNS = [
    "run_id", "index", "track", "track_path", "label", "planner", "params", "seed",
    "iterations_budget", "time_limit_budget", "fly", "status", "solved", "legs", "legs_solved",
    "length", "planning_time_s", "first_solution_s", "iterations", "collision_checks", "nodes",
    "flown", "flight_success", "lap_time_s", "flight_time_s", "planned_duration_s",
    "max_tracking_error_m", "mean_tracking_error_m", "min_clearance_m", "gates_passed",
    "collisions", "failure", "worker_time_s", "cpu_s", "elapsed_s", "max_rss_mb", "waypoints",
    "trial", "uncertainty", "success", "replans", "max_replan_latency_s", "flown_path",
]
LEG_COLUMNS = [
    "run_id", "track", "label", "planner", "seed", "leg", "from", "to", "solved", "length",
    "time_s", "first_solution_s", "iterations", "collision_checks", "nodes", "failure",
    "waypoints",
]
PROGRESS_COLUMNS = ["run_id", "track", "label", "seed", "leg", "time_s", "iterations", "best_cost"]
SWEEP_FILE = "sweep.json"


class RunStore:
    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.runs_d = self.out / "runs.d"
        self.logs = self.out / "logs"
        self.work = self.out / ".work"

    def prepare(self, config_path: str, runs: list[RunSpec], resume: bool,
                resume_hint: str) -> set[str]:
        """Create or reopen the folder; returns the ids of runs already finished."""
        fingerprint = sweep_fingerprint(runs)
        meta_path = self.out / SWEEP_FILE
        if resume:
            if not meta_path.exists():
                raise OutputError(f"{self.out}: no sweep to resume here (no {SWEEP_FILE})")
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
            if meta.get("fingerprint") != fingerprint:
                raise OutputError(
                    f"{config_path}: differs from the config the sweep in {self.out} was started "
                    f"with ({meta.get('config_path')}); use a new --out to run it")
        elif self.runs_d.exists() and any(self.runs_d.glob("*.json")):
            raise OutputError(f"{self.out}: already holds results of a sweep; "
                            f"finish it with: {resume_hint}, or choose another --out")
        for d in (self.out, self.runs_d, self.logs, self.work):
            d.mkdir(parents=True, exist_ok=True)
        for stale in self.work.iterdir():  # what killed runs left behind
            stale.unlink() if stale.is_file() else shutil.rmtree(stale, ignore_errors=True)
        write_json_atomic(meta_path, {
            "config_path": config_path, "fingerprint": fingerprint,
            "runs": [r.run_id for r in runs],
        })
        wanted = {r.run_id for r in runs}
        return {i for i in self.finished_ids() if i in wanted}

    def finished_ids(self) -> list[str]:
        return sorted(p.stem for p in self.runs_d.glob("*.json"))

    def save(self, record: dict) -> None:
        log = record.pop("log", None)
        run_id = record["run"]["run_id"]
        if log is not None:
            (self.logs / f"{run_id}.log").write_text(log, encoding="utf-8")
        write_json_atomic(self.runs_d / f"{run_id}.json", record)

    def log_path(self, run_id: str) -> str:
        return str(self.logs / f"{run_id}.log")

    def records(self) -> list[dict]:
        out = []
        for p in sorted(self.runs_d.glob("*.json")):
            out.append(json.loads(p.read_text(encoding="utf-8")))
        return sorted(out, key=lambda r: (r["run"]["index"], r["run"]["run_id"]))

    def consolidate(self) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
        """Write runs/legs/progress tables from every finished run; returns them."""
        recs = self.records()
        runs = frame([r["run"] for r in recs], RUN_COLUMNS)
        legs = frame([row for r in recs for row in r["legs"]], LEG_COLUMNS)
        progress = frame([row for r in recs for row in r["progress"]], PROGRESS_COLUMNS)
        runs.to_parquet(self.out / "runs.parquet", index=False)
        runs.to_csv(self.out / "runs.csv", index=False)
        legs.to_parquet(self.out / "legs.parquet", index=False)
        legs.to_csv(self.out / "legs.csv", index=False)
        progress.to_parquet(self.out / "progress.parquet", index=False)
        return runs, legs, progress


def frame(rows: list[dict], columns: list[str]) -> pd.DataFrame:
    df = pd.DataFrame(rows, columns=columns)
    if "flight_success" in df:  # bool or missing: keep it a nullable boolean
        df["flight_success"] = df["flight_success"].astype("boolean")
    return df


def load_results(out_dir: str | Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The saved tables of a sweep folder (for `gateplan report`)."""
    out = Path(out_dir)
    missing = [n for n in ("runs.parquet", "legs.parquet", "progress.parquet")
               if not (out / n).exists()]
    if missing and (out / "runs.d").is_dir():
        return RunStore(out).consolidate()
    if missing:
        raise OutputError(f"{out}: not a sweep folder (missing {', '.join(missing)})")
    return (pd.read_parquet(out / "runs.parquet"), pd.read_parquet(out / "legs.parquet"),
            pd.read_parquet(out / "progress.parquet"))
