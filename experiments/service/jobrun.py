"""`python -m experiments.service.jobrun JOB_DIR`: run one job, calling the library directly.

Started by the service (never by a request's content). It takes the job folder's lock (a second
runner of the same job waits, so no run is ever done twice), asks to be stopped if the server
dies (SIGTERM: a sweep stops cleanly and keeps what finished), then runs the job:

- a comparison: `run_sweep` with the `SweepConfig` kept in `input/request.json` (as if read
  from `input/sweep.toml`, the user's file beside its tracks) into `out/` (resuming when `out/`
  holds a started sweep, so no saved run is repeated), while a watcher keeps `progress.json`
  (runs done and failed, the summary per track x planner) and stops the sweep if `out/` grows
  past its cap;
- a race: `experiments.pipeline.race` with the job's `RaceSettings` (what `gateplan race` runs),
  its plan, trajectory, flight, plots and a one-page report written into `out/`.

At the end every file of `out/` names paths relative to the job folder, never the server's.
"""

from __future__ import annotations

import argparse
import ctypes
import fcntl
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path

from experiments.outputs import write_json

EXIT_OUTPUT_CAP = 3


def _follow_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the server died before we asked to follow it
        sys.exit(130)


def _lock(folder: Path):
    lock = open(folder / ".lock", "w")  # noqa: SIM115 (held until exit)
    deadline = time.monotonic() + 60
    while True:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return lock
        except BlockingIOError:
            if time.monotonic() > deadline:
                return None
            time.sleep(0.2)


def _size(folder: Path) -> int:
    total = 0
    for p in folder.rglob("*"):
        try:
            total += p.stat().st_size if p.is_file() else 0
        except OSError:
            pass
    return total


class Watcher:
    """Keeps `progress.json` as the sweep saves runs (each record parsed once) and stops the
    sweep when `out/` passes `max_bytes`."""

    def __init__(self, folder: Path, max_bytes: int) -> None:
        self.folder, self.out, self.max_bytes = folder, folder / "out", max_bytes
        self.runs: dict[str, dict] = {}
        self.legs: list[dict] = []
        self.over = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._last: dict | None = None

    def __enter__(self) -> Watcher:
        self.scan()
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(5)
        self.scan(final=True)

    def _loop(self) -> None:
        n = 0
        while not self._stop.wait(0.5):
            self.scan()
            n += 1
            if n % 4 == 0 and not self.over and _size(self.out) > self.max_bytes:
                self.over = True
                os.kill(os.getpid(), signal.SIGTERM)  # the sweep stops the clean way

    def scan(self, final: bool = False) -> None:
        from experiments.service.summary import conditions, summarize

        runs_d = self.out / "runs.d"
        for p in sorted(runs_d.glob("*.json")) if runs_d.is_dir() else ():
            if p.name.startswith(".") or p.stem in self.runs:
                continue
            try:
                record = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                continue  # being written: the next scan reads it
            self.runs[p.stem] = record["run"]
            self.legs.extend(record.get("legs", []))
        runs = sorted(self.runs.values(), key=lambda r: r.get("index", 0))
        progress = {
            "done": len(runs),
            "failed": sum(r.get("status") != "ok" for r in runs),
            "summary": summarize(runs, self.legs),
            "conditions": conditions(self.out),
        }
        if final:
            progress["bytes"] = _size(self.folder)
        write_progress(self.folder, progress, self._last)
        self._last = progress


def write_progress(folder: Path, progress: dict, last: dict | None = None) -> None:
    from planners.finite import finite

    if progress != last:
        write_json(folder / "progress.json", finite(progress), indent=None)


def run_bench(folder: Path, args: argparse.Namespace, request: dict) -> int:
    """The job's sweep: the `SweepConfig` the service checked (`request.json`), run as if read
    from `input/sweep.toml` (its tracks beside it), into `out/`."""
    from experiments.bench.sweep import SweepOptions, run_sweep
    from experiments.settings import SweepConfig
    from planners.errors import GateplanError, Interrupted

    out = folder / "out"
    # a job submitted before the settings were kept in request.json: its sweep.toml is read
    given = request.get("settings")
    settings = None if given is None else SweepConfig.model_validate(given, strict=False)
    with Watcher(folder, args.max_bytes) as watcher:
        try:
            summary = run_sweep(
                SweepOptions(
                    config=str(folder / "input" / request["config"]),
                    out=str(out),
                    workers=args.workers,
                    resume=(out / "sweep.json").exists(),
                    executor=args.executor,
                    scheduler=args.scheduler,
                    progress_bar=False,
                ),
                settings,
            )
        except Interrupted as e:
            if watcher.over:
                print(f"stopped: the job's output passed {args.max_bytes} bytes (the server's cap)")
                return EXIT_OUTPUT_CAP
            print("\n".join(e.lines))
            return 130
        except GateplanError as e:
            print("\n".join(line.replace(str(folder) + "/", "") for line in e.lines))
            return 2
    relative_paths(out, folder)
    print(f"{summary.skipped + summary.ran} of {summary.total} runs, {summary.failed} failed")
    return 0


def _flown(states) -> list[list[float]]:
    import numpy as np

    track = states[states.phase == "track"].iloc[::4]
    return np.round(track[["x", "y", "z"]].to_numpy(float), 3).tolist()


def run_race(folder: Path) -> int:
    """One race with the job's settings; its files in `out/` and its record in race.json."""
    from experiments.outputs import write_table
    from experiments.pipeline import race
    from experiments.service.ops import honest
    from experiments.settings import RaceSettings
    from experiments.tracks import load_track
    from planners.errors import GateplanError

    request = json.loads((folder / "input" / "request.json").read_text(encoding="utf-8"))
    settings = RaceSettings.model_validate(request["settings"], strict=False)
    out = folder / "out"
    out.mkdir(exist_ok=True)
    track_file = folder / "input" / request["track"]
    plan = trajectory = flight = None
    failure = ""
    t0 = time.perf_counter()
    try:
        track = load_track(track_file, settings.plan.approach)
        result = race(track, settings)
        plan, trajectory, flight = result.plan, result.trajectory, result.flight
        failure = result.failure if not result.success else ""
    except GateplanError as e:
        failure = " ".join(line.replace(str(folder) + "/", "") for line in e.lines)
    record: dict = {
        "settings": settings.model_dump(mode="json"),
        "plan": plan.to_dict() if plan is not None else None,
        "trajectory": (
            {**trajectory.to_dict(), **honest(trajectory, settings.flight.method)}
            if trajectory is not None
            else None
        ),
        "flight": flight.to_dict() if flight is not None else None,
        "flown_path": _flown(flight.states) if flight is not None else [],
        "failure": failure,
        "elapsed_s": time.perf_counter() - t0,
    }
    if plan is not None:
        write_json(out / "plan.json", record["plan"])
    if trajectory is not None:
        write_json(out / "trajectory.json", record["trajectory"])
    if flight is not None:
        write_json(out / "flight.json", record["flight"])
        write_table(flight.states, out / "states.csv", float_format="%.6g")
        from experiments.plots.race import plot_race

        plot_race(plan, flight, out)
    record["run"] = _race_row(request["track"], settings, record, plan, flight)
    record["legs"] = [
        {"leg": i, **{k: v for k, v in leg.items() if k != "waypoints"}}
        for i, leg in enumerate((record["plan"] or {}).get("legs", []))
    ]
    from experiments.service.report import race_report
    from experiments.service.summary import summarize
    from planners.finite import finite

    write_json(out / "race.json", finite(record))
    race_report(out, record)
    relative_paths(out, folder)
    ok = record["run"]["status"] == "ok"
    write_progress(
        folder,
        {
            "done": 1,
            "failed": 0 if ok else 1,
            "summary": summarize([record["run"]]),
            "bytes": _size(folder),
        },
    )
    print(f"race: {'success' if ok else 'failed: ' + failure}")
    return 0


def _race_row(track_file: str, settings, record: dict, plan, flight) -> dict:
    p = record["plan"] or {}
    legs = p.get("legs", [])
    success = bool(flight is not None and flight.success)
    return {
        "run_id": "race",
        "index": 0,
        "track": Path(track_file).stem,
        "label": settings.plan.planner,
        "planner": settings.plan.planner,
        "seed": settings.plan.seed,
        "status": "ok" if success else "failed",
        "solved": bool(plan is not None and plan.solved),
        "length": p.get("length"),
        "planning_time_s": sum(leg.get("time_s") or 0.0 for leg in legs) if legs else None,
        "flown": flight is not None,
        "flight_success": success,
        "lap_time_s": record["flight"]["lap_time_s"] if flight is not None else None,
        "race_time_s": record["flight"].get("race_time_s") if flight is not None else None,
        "trajectory": settings.flight.method,
        "sim": settings.flight.sim,  # the simulator that flew
        "trajectory_made": (record["trajectory"] or {}).get("method"),
        "failure": record["failure"],
        "waypoints": p.get("waypoints", []),
        "flown_path": record["flown_path"],
    }


TEXT_SUFFIXES = (".csv", ".md", ".html", ".json", ".log", ".txt", ".tex")


def relative_paths(out: Path, folder: Path) -> None:
    """Every path of the job folder in `out/`'s files made relative to the folder (the tables,
    the OMPL logs and database, the reports): a downloaded file names no server path."""
    prefixes = [str(folder) + "/", str(folder.resolve()) + "/"]
    for p in out.rglob("*"):
        if not p.is_file() or p.is_symlink() or "runs.d" in p.parts:
            continue
        if p.suffix in TEXT_SUFFIXES:
            text = p.read_text(encoding="utf-8", errors="surrogateescape")
            new = text
            for prefix in prefixes:
                new = new.replace(prefix, "")
            if new != text:
                from experiments.outputs import write_bytes

                write_bytes(p, new.encode("utf-8", errors="surrogateescape"))
        elif p.suffix == ".parquet":
            _relative_parquet(p, prefixes)
        elif p.suffix == ".db":
            _relative_sqlite(p, prefixes)


def _relative_parquet(path: Path, prefixes: list[str]) -> None:
    import pandas as pd

    from experiments.outputs import write_table

    df = pd.read_parquet(path)
    changed = False
    for col in df.columns:
        if df[col].dtype == object or pd.api.types.is_string_dtype(df[col]):
            s = df[col]
            for prefix in prefixes:
                s = s.map(lambda v, pre=prefix: v.replace(pre, "") if isinstance(v, str) else v)
            if not s.equals(df[col]):
                df[col], changed = s, True
    if changed:
        write_table(df, path)


def _relative_sqlite(path: Path, prefixes: list[str]) -> None:
    import sqlite3

    con = sqlite3.connect(path)
    try:
        tables = [r[0] for r in con.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        for t in tables:
            cols = [r[1] for r in con.execute(f'PRAGMA table_info("{t}")')]
            for c in cols:
                for prefix in prefixes:
                    con.execute(
                        f'UPDATE "{t}" SET "{c}" = replace("{c}", ?, \'\') '
                        f'WHERE typeof("{c}") = \'text\' AND instr("{c}", ?) > 0',
                        (prefix, prefix),
                    )
        con.commit()
    finally:
        con.close()


def main() -> int:
    ap = argparse.ArgumentParser(allow_abbrev=False)
    ap.add_argument("folder")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--parent", type=int, default=os.getppid())
    ap.add_argument("--executor", choices=("local", "dask"), default="local")
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--max-bytes", type=int, default=256 * 1024**2)
    args = ap.parse_args()
    _follow_parent(args.parent)
    folder = Path(args.folder).resolve()
    if _lock(folder) is None:
        print("another runner still holds this job")
        return 75
    request = json.loads((folder / "input" / "request.json").read_text(encoding="utf-8"))
    if request["kind"] == "race":
        return run_race(folder)
    return run_bench(folder, args, request)


if __name__ == "__main__":
    sys.exit(main())
