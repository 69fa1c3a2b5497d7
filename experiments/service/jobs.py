"""Long work as jobs: a sweep (or one race) run by `gateplan bench` in a process of its own,
kept on disk under the jobs folder so it outlives the server.

A job folder holds `job.json` (status, times), `input/` (the config as `gateplan bench` reads
it and the tracks it names, written by the service: a request names no server file), `out/`
(the sweep's folder) and `job.log`. Jobs run one at a time in submission order. A job that was
queued or running when the server stopped is queued again at the next start and resumes:
`gateplan bench --resume` skips every run already saved, so no run is repeated. The runner
process holds a lock on its folder, so two servers never run one job. Finished jobs beyond the
count, age or size limits are deleted, oldest first.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import threading
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from collision.gates import DEFAULT_APPROACH
from experiments.bench.worker import write_json_atomic
from experiments.service import tomlout
from experiments.service.models import JOB_BENCH_KEYS
from experiments.service.ops import RequestError, finite, guard_track_text, shipped_track_files

TERMINAL = ("done", "failed", "cancelled")


@dataclass(frozen=True)
class JobLimits:
    max_runs: int = 500  # runs in one job
    max_iterations: int = 1_000_000  # per leg
    max_time_limit: float = 10.0  # s per leg
    max_run_timeout: float = 600.0
    max_queued: int = 8  # jobs waiting; one more is 429
    max_jobs: int = 200  # stored; the oldest finished are deleted beyond
    max_age_s: float = 30 * 86400
    max_bytes: int = 2 * 1024**3


class JobBusy(Exception):
    """Too many jobs are waiting."""


def _now() -> float:
    return round(time.time(), 3)


def _track_file(entry: Any, uploads: dict[str, str], where: str, folder: Path) -> str:
    """Write the track an entry names (a shipped name or an uploaded file's name) into the job
    folder; its path there."""
    if (
        not isinstance(entry, str)
        or not entry
        or "/" in entry
        or "\\" in entry
        or entry.startswith(".")
        or any(c in entry for c in "*?[]")
    ):
        raise RequestError(
            f"{where}: expected a shipped track name or the name of a track in "
            f"'tracks', got {entry!r} (no paths or globs)",
            where,
        )
    shipped = shipped_track_files()
    stem = Path(entry).stem
    if entry in uploads:
        fmt = guard_track_text(uploads[entry], None, entry)
        suffix = ".yaml" if fmt == "scg" else ".toml"
        target = folder / (stem + suffix)
        target.write_text(uploads[entry], encoding="utf-8")
    elif entry in shipped or (stem in shipped and Path(shipped[stem]).name == entry):
        src = shipped[entry if entry in shipped else stem]
        target = folder / Path(src).name
        shutil.copyfile(src, target)
    else:
        names = ", ".join([*shipped, *uploads])
        raise RequestError(f"{where}: unknown track {entry!r} (known: {names})", where)
    return str(target)


def _check_caps(bench: dict, limits: JobLimits, where: str) -> None:
    def number(key):
        v = bench.get(key)
        return v if isinstance(v, int | float) and not isinstance(v, bool) else None

    it, tl, rt = number("iterations"), number("time_limit"), number("run_timeout")
    if it is not None and it > limits.max_iterations:
        raise RequestError(
            f"{where}.iterations: at most {limits.max_iterations} per leg, got {it}",
            f"{where}.iterations",
        )
    if tl is not None and tl > limits.max_time_limit:
        raise RequestError(
            f"{where}.time_limit: at most {limits.max_time_limit:g} s per leg, got {tl:g}",
            f"{where}.time_limit",
        )
    if rt is not None and rt > limits.max_run_timeout:
        raise RequestError(
            f"{where}.run_timeout: at most {limits.max_run_timeout:g} s, got {rt:g}",
            f"{where}.run_timeout",
        )
    if "run_timeout" not in bench:
        bench["run_timeout"] = limits.max_run_timeout


def bench_config(
    data: dict, uploads: dict[str, str], limits: JobLimits, folder: Path, where: str = "config"
) -> dict:
    """The sweep config to write: tracks replaced by files in the job folder, caps applied;
    plugins are refused (a request loads no code)."""
    if not isinstance(data.get("bench"), dict):
        raise RequestError(f"{where}: missing required table [bench]", f"{where}.bench")
    bench = dict(data["bench"])
    for key in sorted(set(bench) - JOB_BENCH_KEYS):
        why = (
            "a request cannot load plugins"
            if key == "plugins"
            else f"unknown key (allowed: {', '.join(sorted(JOB_BENCH_KEYS))})"
        )
        raise RequestError(f"{where}.bench.{key}: {why}", f"{where}.bench.{key}")
    tracks = bench.get("tracks")
    tracks = [tracks] if isinstance(tracks, str) else tracks
    if not isinstance(tracks, list) or not tracks:
        raise RequestError(
            f"{where}.bench.tracks: expected a non-empty list of track names",
            f"{where}.bench.tracks",
        )
    folder.mkdir(parents=True, exist_ok=True)
    bench["tracks"] = [
        _track_file(t, uploads, f"{where}.bench.tracks[{i}]", folder) for i, t in enumerate(tracks)
    ]
    _check_caps(bench, limits, f"{where}.bench")
    seeds = bench.get("seeds")
    n_seeds = len(seeds) if isinstance(seeds, list) else seeds if isinstance(seeds, int) else 1
    planners = data.get("planners")
    n_runs = (
        len(bench["tracks"])
        * (len(planners) if isinstance(planners, list) else 1)
        * max(1, int(n_seeds))
    )
    if n_runs > limits.max_runs:
        raise RequestError(
            f"{where}: {n_runs} runs, at most {limits.max_runs} per job", f"{where}.bench.seeds"
        )
    return {**data, "bench": bench}


def race_config(req: dict) -> dict:
    """A race job (plan + fly one track) as a one-run sweep with flying on."""
    bench = {
        "name": "race",
        "tracks": [req.get("track_name") or req.get("filename") or "track.toml"],
        "seeds": [int(req.get("seed", 0))],
        "fly": True,
        "approach": req.get("approach", DEFAULT_APPROACH),
        "simplify": req.get("simplify", False),
        "dims": req.get("dims", 3),
    }
    if req.get("iterations") is not None:
        bench["iterations"] = req["iterations"]
    if req.get("time_limit") is not None:
        bench["time_limit"] = req["time_limit"]
    if "iterations" not in bench and "time_limit" not in bench:
        bench["iterations"] = 2000
    planner = {"name": req.get("planner", "biased-rrtstar"), **(req.get("params") or {})}
    out: dict = {"bench": bench, "planners": [planner]}
    if req.get("flight"):
        out["flight"] = dict(req["flight"])
    return out


class JobStore:
    def __init__(
        self,
        root: str | Path,
        workers: int = 2,
        limits: JobLimits = JobLimits(),  # noqa: B008
        plugins: tuple[str, ...] = (),
        python: str = sys.executable,
        executor: str = "local",
        scheduler: str | None = None,
    ) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.workers = workers
        self.limits = limits
        self.plugins = tuple(plugins)
        self.python = python
        self.executor, self.scheduler = executor, scheduler
        self._lock = threading.RLock()
        self._queue: list[str] = []
        self._wake = threading.Condition(self._lock)
        self._procs: dict[str, subprocess.Popen] = {}
        self._stopping = False
        self._thread: threading.Thread | None = None

    # -- records -------------------------------------------------------------------------
    def folder(self, job_id: str) -> Path:
        if not job_id or not all(c.isalnum() or c in "-_" for c in job_id):
            raise KeyError(job_id)
        return self.root / job_id

    def _read(self, job_id: str) -> dict:
        path = self.folder(job_id) / "job.json"
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise KeyError(job_id) from None

    def _write(self, job: dict) -> None:
        write_json_atomic(self.folder(job["id"]) / "job.json", job)

    def _update(self, job_id: str, **changes) -> dict:
        with self._lock:
            job = {**self._read(job_id), **changes}
            self._write(job)
            return job

    def get(self, job_id: str) -> dict:
        """The job with its progress: runs done (saved) of total, failed."""
        job = self._read(job_id)
        out = self.folder(job_id) / "out"
        done = failed = 0
        for p in (out / "runs.d").glob("*.json") if (out / "runs.d").is_dir() else ():
            done += 1
            try:
                failed += json.loads(p.read_text(encoding="utf-8"))["run"]["status"] != "ok"
            except (OSError, ValueError, KeyError):
                pass
        return {**job, "done": done, "failed": failed}

    def jobs(self) -> list[dict]:
        jobs = []
        for d in sorted(self.root.iterdir()) if self.root.is_dir() else ():
            try:
                jobs.append(self.get(d.name))
            except KeyError:
                continue
        return sorted(jobs, key=lambda j: j["created"])

    # -- submission ----------------------------------------------------------------------
    def prepare(self, kind: str, config: dict, uploads: dict[str, str]) -> tuple[str, str]:
        """Write a new job's folder (config and tracks); (job id, config path). The caller
        checks the config (in a plan worker) and then `enqueue`s or `discard`s the job."""
        with self._lock:
            if len(self._queue) >= self.limits.max_queued:
                raise JobBusy(
                    f"{len(self._queue)} jobs are waiting (at most "
                    f"{self.limits.max_queued}); try again later"
                )
        job_id = secrets.token_urlsafe(16)
        folder = self.root / job_id
        try:
            where = "config" if kind == "bench" else "track"
            data = bench_config(config, uploads, self.limits, folder / "input", where)
            path = folder / "input" / "config.toml"
            path.write_text(tomlout.dumps(data), encoding="utf-8")
        except BaseException:
            self.discard(job_id)
            raise
        return job_id, str(path)

    def discard(self, job_id: str) -> None:
        shutil.rmtree(self.root / job_id, ignore_errors=True)

    def enqueue(self, job_id: str, kind: str, total: int) -> dict:
        data = tomllib.loads((self.folder(job_id) / "input" / "config.toml").read_text())
        job = {
            "id": job_id,
            "kind": kind,
            "name": data["bench"].get("name", kind),
            "status": "queued",
            "created": _now(),
            "started": None,
            "finished": None,
            "total": int(total),
            "error": "",
            "exit_code": None,
        }
        with self._lock:
            self._write(job)
            self._queue.append(job_id)
            self._wake.notify_all()
        return self.get(job_id)

    def cancel(self, job_id: str) -> dict:
        with self._lock:
            job = self._read(job_id)
            if job["status"] in TERMINAL:
                return self.get(job_id)
            if job_id in self._queue:
                self._queue.remove(job_id)
                self._update(job_id, status="cancelled", finished=_now())
            else:
                self._update(job_id, status="cancelling")
                proc = self._procs.get(job_id)
                if proc is not None and proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
        return self.get(job_id)

    # -- running -------------------------------------------------------------------------
    def start(self) -> None:
        """Queue again what was queued or running when the server stopped; start the runner."""
        self.prune()
        for job in self.jobs():
            if job["status"] in ("queued", "running", "cancelling"):
                if job["status"] == "cancelling":
                    self._update(job["id"], status="cancelled", finished=_now())
                    continue
                self._update(job["id"], status="queued")
                self._queue.append(job["id"])
        self._thread = threading.Thread(target=self._loop, name="gateplan-jobs", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        while True:
            with self._lock:
                while not self._queue and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                job_id = self._queue.pop(0)
            try:
                self._run(job_id)
            except Exception as e:  # the runner must outlive any one job
                self._update(
                    job_id,
                    status="failed",
                    finished=_now(),
                    error=f"runner: {type(e).__name__}: {e}",
                )
            self.prune()

    def _run(self, job_id: str) -> None:
        folder = self.folder(job_id)
        env = dict(os.environ)
        env.pop("GATEPLAN_PLUGINS", None)
        if self.plugins:
            env["GATEPLAN_PLUGINS"] = ",".join(self.plugins)
        cmd = [
            self.python,
            "-m",
            "experiments.service.jobrun",
            str(folder),
            "--workers",
            str(self.workers),
            "--parent",
            str(os.getpid()),
            "--executor",
            self.executor,
        ]
        if self.scheduler:
            cmd += ["--scheduler", self.scheduler]
        with self._lock:
            if self._stopping:
                return
            started = self._read(job_id).get("started") or _now()
            self._update(job_id, status="running", started=started)
            log = open(folder / "job.log", "ab")  # noqa: SIM115 (the child writes it)
            proc = subprocess.Popen(
                cmd,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                cwd=folder / "input",
                stdin=subprocess.DEVNULL,
            )
            log.close()
            self._procs[job_id] = proc
        code = proc.wait()
        with self._lock:
            self._procs.pop(job_id, None)
            status = self._read(job_id)["status"]
            if self._stopping and status == "running":
                self._update(job_id, status="queued")  # resumed at the next start
            elif status == "cancelling":
                self._update(job_id, status="cancelled", finished=_now(), exit_code=code)
            elif code == 0:
                self._update(job_id, status="done", finished=_now(), exit_code=code)
            else:
                self._update(
                    job_id,
                    status="failed",
                    finished=_now(),
                    exit_code=code,
                    error=self._tail(folder / "job.log"),
                )

    @staticmethod
    def _tail(path: Path) -> str:
        try:
            lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        text = "\n".join(lines[-5:])
        return text.replace(str(path.parent), "<job>")

    def close(self, timeout: float = 20.0) -> None:
        """Stop the runner; a running job is stopped cleanly (saved runs kept) and queued."""
        with self._lock:
            self._stopping = True
            self._wake.notify_all()
            procs = list(self._procs.values())
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        for p in procs:
            try:
                p.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
        if self._thread is not None:
            self._thread.join(5)

    # -- results -------------------------------------------------------------------------
    def out(self, job_id: str) -> Path:
        return self.folder(job_id) / "out"

    def files(self, job_id: str) -> list[str]:
        out = self.out(job_id)
        if not out.is_dir():
            return []
        names = []
        for p in sorted(out.rglob("*")):
            rel = p.relative_to(out)
            if (
                p.is_file()
                and not any(part.startswith(".") for part in rel.parts)
                and rel.parts[0] != "runs.d"
                and rel.as_posix() != "sweep.json"
            ):
                names.append(rel.as_posix())
        return names

    def file(self, job_id: str, name: str) -> Path:
        if name not in self.files(job_id):
            raise KeyError(name)
        return self.out(job_id) / name

    def results(self, job_id: str) -> dict:
        from experiments.bench.storage import RunStore

        store = RunStore(self.out(job_id))
        records = store.records() if store.runs_d.is_dir() else []
        runs = [{k: v for k, v in r["run"].items() if k != "track_path"} for r in records]
        legs = [row for r in records for row in r["legs"]]
        return finite(
            {"runs": runs, "legs": legs, "summary": summary(runs), "files": self.files(job_id)}
        )

    # -- limits --------------------------------------------------------------------------
    def prune(self) -> list[str]:
        """Delete finished jobs past the age limit, then the oldest beyond count and size."""
        finished = [j for j in self.jobs() if j["status"] in TERMINAL]
        finished.sort(key=lambda j: j["created"])
        removed = []
        now = time.time()
        sizes = {j["id"]: _size(self.folder(j["id"])) for j in finished}
        count = len(self.jobs())
        total = sum(_size(self.root / d.name) for d in self.root.iterdir() if d.is_dir())
        for j in finished:
            old = now - j["created"] > self.limits.max_age_s
            if old or count > self.limits.max_jobs or total > self.limits.max_bytes:
                shutil.rmtree(self.folder(j["id"]), ignore_errors=True)
                removed.append(j["id"])
                count -= 1
                total -= sizes[j["id"]]
        return removed


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def summary(runs: list[dict]) -> list[dict]:
    """One row per planner config: runs, solved, median length and planning time."""
    import statistics

    rows: dict[str, dict] = {}
    for r in runs:
        row = rows.setdefault(
            r["label"],
            {
                "label": r["label"],
                "planner": r["planner"],
                "runs": 0,
                "solved": 0,
                "_len": [],
                "_time": [],
            },
        )
        row["runs"] += 1
        if r.get("solved"):
            row["solved"] += 1
            if r.get("length") is not None:
                row["_len"].append(r["length"])
        if r.get("planning_time_s") is not None:
            row["_time"].append(r["planning_time_s"])
    out = []
    for row in rows.values():
        lengths, times = row.pop("_len"), row.pop("_time")
        row["solved_pct"] = 100.0 * row["solved"] / row["runs"] if row["runs"] else 0.0
        row["median_length"] = statistics.median(lengths) if lengths else None
        row["median_time_s"] = statistics.median(times) if times else None
        out.append(row)
    return out


class _ConfigTextError(RequestError):
    def __init__(self, lines: str | list[str]) -> None:
        super().__init__(lines, "config")


def parse_config_text(text: str) -> dict:
    """A job's sweep config text, parsed by the hardened reader (bounded nesting and values)."""
    from experiments.safe_parse import loads_toml

    return loads_toml(text, "config", _ConfigTextError)
