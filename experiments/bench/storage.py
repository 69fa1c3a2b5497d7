"""The output folder of a sweep: one small file per finished run, consolidated into tables.

A run's record is written to `runs.d/<run_id>.json` (temp file + rename) the moment it finishes,
so a killed sweep loses only the runs in flight and a resumed one sees exactly which are done.
`consolidate` turns the folder into `runs`, `legs` (Parquet + CSV) and `progress` (Parquet).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pandas as pd

from experiments.bench.records import INT_COLUMNS, LEG_COLUMNS, PROGRESS_COLUMNS, RUN_COLUMNS
from experiments.bench.spec import RunSpec, sweep_fingerprint
from experiments.outputs import (
    FolderLock,
    check_folder_writable,
    write_json,
    write_table,
    write_text,
)
from planners.errors import OutputError

SWEEP_FILE = "sweep.json"
LOCK_FILE = ".gateplan.lock"


def check_sweep_out(out: str | Path, flag: str = "--out") -> None:
    """Before any work: `out` is a new folder (its parent writable) or a sweep folder, never a
    file nor a folder of the user's own (its report.md / runs.csv would be overwritten)."""
    p = Path(out)
    label = f"{flag} {out}"
    if p.exists() and not p.is_dir():
        raise OutputError(f"{label}: is a file, not a folder")
    if p.is_dir():
        if not (p / SWEEP_FILE).is_file():
            others = sorted(n for n in os.listdir(p) if n != LOCK_FILE)
            if others:
                shown = ", ".join(others[:3]) + (", ..." if len(others) > 3 else "")
                raise OutputError(
                    f"{label}: exists and is not a sweep folder (holds {shown}); "
                    "choose a new folder"
                )
        check_folder_writable(p, label)
        return
    ancestor = p.absolute().parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    check_folder_writable(ancestor, label)


class RunStore:
    def __init__(self, out_dir: str | Path) -> None:
        self.out = Path(out_dir)
        self.runs_d = self.out / "runs.d"
        self.logs = self.out / "logs"
        self.work = self.out / ".work"
        self.lock = FolderLock(self.out, LOCK_FILE)

    def prepare(
        self, config_path: str, runs: list[RunSpec], resume: bool, resume_hint: str
    ) -> set[str]:
        """Create or reopen the folder and lock it (until `close`); returns the ids of runs
        already finished."""
        check_sweep_out(self.out)
        if resume and not (self.out / SWEEP_FILE).exists():  # before anything is created
            raise OutputError(f"{self.out}: no sweep to resume here (no {SWEEP_FILE})")
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise OutputError(
                f"--out {self.out}: cannot create the folder ({e.strerror})"
            ) from None
        self.lock.acquire()
        try:
            return self._prepare(config_path, runs, resume, resume_hint)
        except BaseException:
            self.lock.release()
            raise

    def close(self) -> None:
        self.lock.release()

    def _prepare(
        self, config_path: str, runs: list[RunSpec], resume: bool, resume_hint: str
    ) -> set[str]:
        fingerprint = sweep_fingerprint(runs)
        meta_path = self.out / SWEEP_FILE
        if resume:  # `prepare` made sure the folder holds a sweep.json
            meta = json.loads(meta_path.read_text(encoding="utf-8"))
            if meta.get("fingerprint") != fingerprint:
                raise OutputError(
                    f"{config_path}: differs from the config the sweep in {self.out} was started "
                    f"with ({meta.get('config_path')}); use a new --out to run it"
                )
        elif self.record_paths():
            raise OutputError(
                f"{self.out}: already holds results of a sweep; "
                f"finish it with: {resume_hint}, or choose another --out"
            )
        for d in (self.out, self.runs_d, self.logs, self.work):
            d.mkdir(parents=True, exist_ok=True)
        self.clear_work()
        write_json(
            meta_path,
            {
                "config_path": config_path,
                "fingerprint": fingerprint,
                "runs": [r.run_id for r in runs],
            },
            indent=None,
        )
        wanted = {r.run_id for r in runs}
        return {i for i in self.finished_ids() if i in wanted}

    def record_paths(self) -> list[Path]:
        """The finished runs' records (never a hidden temp file of a write in progress)."""
        return sorted(p for p in self.runs_d.glob("*.json") if not p.name.startswith("."))

    def finished_ids(self) -> list[str]:
        return [p.stem for p in self.record_paths()]

    def save(self, record: dict) -> None:
        """The run's log into logs/ (whole: it was written in .work/ as the run went, or came
        back with the record), then its record: from then on the run counts as finished."""
        log = record.pop("log", None)
        run_id = record["run"]["run_id"]
        if log is not None:
            write_text(self.logs / f"{run_id}.log", log)
        elif os.path.exists(self.log_path(run_id)):
            os.replace(self.log_path(run_id), self.logs / f"{run_id}.log")
        write_json(self.runs_d / f"{run_id}.json", record, indent=None)

    def clear_work(self) -> None:
        """Drop what runs that did not finish left in .work/ (results, logs): they are redone."""
        for stale in self.work.iterdir():
            stale.unlink() if stale.is_file() else shutil.rmtree(stale, ignore_errors=True)

    def log_path(self, run_id: str) -> str:
        """Where a local run's process writes its output while it runs (moved by `save`)."""
        return str(self.work / f"{run_id}.log")

    def records(self) -> list[dict]:
        out = []
        for p in self.record_paths():
            out.append(json.loads(p.read_text(encoding="utf-8")))
        return sorted(out, key=lambda r: (r["run"]["index"], r["run"]["run_id"]))

    def consolidate(self) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
        """Write runs/legs/progress tables from every finished run; returns them."""
        recs = self.records()
        runs = frame([r["run"] for r in recs], RUN_COLUMNS)
        legs = frame([row for r in recs for row in r["legs"]], LEG_COLUMNS)
        progress = frame([row for r in recs for row in r["progress"]], PROGRESS_COLUMNS)
        for name, df in (("runs", runs), ("legs", legs), ("progress", progress)):
            write_table(df, self.out / f"{name}.parquet")
            if name != "progress":
                write_table(df, self.out / f"{name}.csv")
        return runs, legs, progress


def frame(rows: list[dict], columns: list[str]) -> pd.DataFrame:
    # Integers: int64 in the tables; a value beyond int64 (the config's bounds should stop it
    # earlier) is kept exactly as text rather than crashing the Parquet writer.
    df = pd.DataFrame(rows, columns=columns)
    if "flight_success" in df:  # bool or missing: keep it a nullable boolean
        df["flight_success"] = df["flight_success"].astype("boolean")
    for col in INT_COLUMNS:
        if col in df:
            df[col] = int_column(df[col])
    return df


INT64 = (-(2**63), 2**63 - 1)


def int_column(values: pd.Series) -> pd.Series:
    """A nullable int64 column, or exact text when some value does not fit in 64 bits."""

    def fits(v) -> bool:
        return v is None or (isinstance(v, float) and v != v) or INT64[0] <= int(v) <= INT64[1]

    if all(fits(v) for v in values):
        return pd.to_numeric(values, errors="coerce").astype("Int64")
    return values.map(lambda v: None if v is None or v != v else str(int(v))).astype("string")


def load_results(out_dir: str | Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """The saved tables of a sweep folder (for `gateplan report`)."""
    out = Path(out_dir)
    missing = [
        n for n in ("runs.parquet", "legs.parquet", "progress.parquet") if not (out / n).exists()
    ]
    if missing and (out / "runs.d").is_dir():
        return RunStore(out).consolidate()
    if missing:
        raise OutputError(f"{out}: not a sweep folder (missing {', '.join(missing)})")
    return (
        pd.read_parquet(out / "runs.parquet"),
        pd.read_parquet(out / "legs.parquet"),
        pd.read_parquet(out / "progress.parquet"),
    )
