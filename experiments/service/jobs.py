"""Long work as jobs: a sweep or one race, run by `experiments.service.jobrun` in a process of
its own and kept on disk under the jobs folder, so it outlives the server.

A job folder holds `job.json` (the index: status, times, counts, summary; written atomically
by the server), `progress.json` (runs done and failed, the summary, bytes: written atomically by
the runner), `input/` (the request as the runner reads it, the sweep config text, the tracks:
a request names no server file), `out/` (the sweep's or the race's folder) and `job.log` (the
runner's output, capped). Listing reads only the two small index files of each job, cached by
modification time, so it never parses a run.

Jobs run one at a time per lane, in submission order: the "line" lane for jobs that compute the
time-optimal racing line (minutes of IPOPT), the "plan" lane for the rest, so a racing-line job
never holds up a comparison. A job that was queued or running when the server stopped is queued
again at the next start and resumes without repeating a saved run; so does one whose runner was
killed, through `resume`. Finished jobs beyond the count, age or size limits are deleted,
oldest first.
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from experiments.outputs import write_json

TERMINAL = ("done", "failed", "cancelled")
RESUMABLE = ("failed", "cancelled")
LANES = ("plan", "line")
LOG_CAP = 1024 * 1024  # bytes of runner output kept in job.log; the rest is counted, not kept


@dataclass(frozen=True)
class JobLimits:
    max_runs: int = 500  # runs in one job, over every axis of the sweep
    max_iterations: int = 1_000_000  # per leg
    max_time_limit: float = 10.0  # s per leg
    max_run_timeout: float = 600.0
    max_queued: int = 8  # jobs waiting over both lanes; one more is 429
    max_jobs: int = 200  # stored; the oldest finished are deleted beyond
    max_age_s: float = 30 * 86400
    max_bytes: int = 2 * 1024**3  # every job together
    max_job_bytes: int = 256 * 1024**2  # one job's out/: the runner stops beyond


class JobBusy(Exception):
    """Too many jobs are waiting."""


class NotResumable(Exception):
    """Only a failed or cancelled job can be resumed."""


def _now() -> float:
    return round(time.time(), 3)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def signal_name(code: int) -> str:
    try:
        return signal.Signals(-code).name
    except ValueError:
        return f"signal {-code}"


class JobStore:
    """The jobs folder: submission, the two lanes' runners, the index, the limits."""

    def __init__(
        self,
        root: str | Path,
        workers: int = 2,
        limits: JobLimits = JobLimits(),  # noqa: B008 (frozen)
        plugins: tuple[str, ...] = (),
        python: str = sys.executable,
        executor: str = "local",
        scheduler: str | None = None,
        line_workers: int = 1,
    ) -> None:
        self.root = Path(root).resolve()  # resolved once: runners start in other folders
        self.root.mkdir(parents=True, exist_ok=True)
        self.workers = {"plan": workers, "line": line_workers}
        self.limits = limits
        self.plugins = tuple(plugins)
        self.python = python
        self.executor, self.scheduler = executor, scheduler
        self._lock = threading.RLock()
        self._wake = threading.Condition(self._lock)
        self._queues: dict[str, list[str]] = {lane: [] for lane in LANES}
        self._reserved = 0  # submissions between `reserve` and `enqueue`/`discard`
        self._procs: dict[str, subprocess.Popen] = {}
        self._cache: dict[str, tuple[tuple, dict]] = {}
        self._stopping = False
        self._threads: list[threading.Thread] = []

    # -- the index -----------------------------------------------------------------------
    def folder(self, job_id: str) -> Path:
        if not job_id or len(job_id) > 64 or not all(c.isalnum() or c in "-_" for c in job_id):
            raise KeyError(job_id)
        return self.root / job_id

    def _read(self, job_id: str) -> dict:
        job = _read_json(self.folder(job_id) / "job.json")
        if job is None:
            raise KeyError(job_id)
        return job

    def _write(self, job: dict) -> None:
        write_json(self.folder(job["id"]) / "job.json", job)

    def _update(self, job_id: str, **changes) -> dict:
        with self._lock:
            job = {**self._read(job_id), **changes}
            self._write(job)
            return job

    def get(self, job_id: str) -> dict:
        """The job's index: its record and the runner's progress (cached by mtime)."""
        folder = self.folder(job_id)
        paths = (folder / "job.json", folder / "progress.json")
        try:
            key = tuple(p.stat().st_mtime_ns if p.exists() else 0 for p in paths)
        except OSError:
            raise KeyError(job_id) from None
        hit = self._cache.get(job_id)
        if hit is not None and hit[0] == key:
            return hit[1]
        job = self._read(job_id)
        progress = _read_json(paths[1]) or {}
        out = {
            **job,
            "done": int(progress.get("done", 0)),
            "failed": int(progress.get("failed", 0)),
            "summary": progress.get("summary", []),
            "conditions": progress.get("conditions"),
            "bytes": int(progress.get("bytes", 0)),
        }
        self._cache[job_id] = (key, out)
        return out

    def jobs(self) -> list[dict]:
        """Every job, newest first."""
        out = []
        for d in os.scandir(self.root) if self.root.is_dir() else ():
            try:
                out.append(self.get(d.name))
            except KeyError:
                continue
        return sorted(out, key=lambda j: (j["created"], j["id"]), reverse=True)

    def page(self, limit: int, before: str | None) -> dict:
        """Up to `limit` jobs, newest first, older than job `before`; `next` pages on."""
        jobs = self.jobs()
        if before is not None:
            ids = [j["id"] for j in jobs]
            if before not in ids:
                raise KeyError(before)
            jobs = jobs[ids.index(before) + 1 :]
        page = jobs[:limit]
        more = len(jobs) > limit
        return {"jobs": page, "next": page[-1]["id"] if more and page else None}

    # -- submission ----------------------------------------------------------------------
    def reserve(self) -> str:
        """A new job id and its place in the queue, taken atomically (429 when full)."""
        with self._lock:
            waiting = sum(len(q) for q in self._queues.values()) + self._reserved
            if waiting >= self.limits.max_queued:
                raise JobBusy(
                    f"{waiting} jobs are waiting (at most {self.limits.max_queued}); "
                    "try again later"
                )
            self._reserved += 1
        job_id = secrets.token_urlsafe(16)
        (self.root / job_id / "input").mkdir(parents=True)
        return job_id

    def discard(self, job_id: str) -> None:
        """Give up a reserved job (its request was refused)."""
        with self._lock:
            self._reserved = max(0, self._reserved - 1)
        shutil.rmtree(self.root / job_id, ignore_errors=True)

    def enqueue(self, job_id: str, kind: str, name: str, lane: str, total: int) -> dict:
        job = {
            "id": job_id,
            "kind": kind,
            "name": name,
            "lane": lane,
            "status": "queued",
            "created": _now(),
            "started": None,
            "finished": None,
            "total": int(total),
            "error": "",
            "exit_code": None,
        }
        with self._lock:
            self._reserved = max(0, self._reserved - 1)
            self._write(job)
            self._queues[lane].append(job_id)
            self._wake.notify_all()
        return self.get(job_id)

    def cancel(self, job_id: str) -> dict:
        with self._lock:
            job = self._read(job_id)
            if job["status"] in TERMINAL:
                return self.get(job_id)
            queue = self._queues[job.get("lane", "plan")]
            if job_id in queue:
                queue.remove(job_id)
                self._update(job_id, status="cancelled", finished=_now())
            else:
                self._update(job_id, status="cancelling")
                proc = self._procs.get(job_id)
                if proc is not None and proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)
        return self.get(job_id)

    def resume(self, job_id: str) -> dict:
        """Queue a failed or cancelled job again: its saved runs are kept, not repeated."""
        with self._lock:
            job = self._read(job_id)
            if job["status"] not in RESUMABLE:
                raise NotResumable(
                    f"job {job_id} is {job['status']}; only a failed or cancelled job resumes"
                )
            waiting = sum(len(q) for q in self._queues.values()) + self._reserved
            if waiting >= self.limits.max_queued:
                raise JobBusy(f"{waiting} jobs are waiting; try again later")
            self._update(job_id, status="queued", finished=None, error="", exit_code=None)
            self._queues[job.get("lane", "plan")].append(job_id)
            self._wake.notify_all()
        return self.get(job_id)

    # -- running -------------------------------------------------------------------------
    def start(self) -> None:
        """Queue again what was queued or running when the server stopped; start the runners."""
        self.prune()
        for job in sorted(self.jobs(), key=lambda j: j["created"]):
            if job["status"] == "cancelling":
                self._update(job["id"], status="cancelled", finished=_now())
            elif job["status"] in ("queued", "running"):
                self._update(job["id"], status="queued")
                self._queues[job.get("lane", "plan")].append(job["id"])
        for lane in LANES:
            t = threading.Thread(target=self._loop, args=(lane,), name=f"jobs-{lane}", daemon=True)
            t.start()
            self._threads.append(t)

    def _loop(self, lane: str) -> None:
        while True:
            with self._lock:
                while not self._queues[lane] and not self._stopping:
                    self._wake.wait()
                if self._stopping:
                    return
                job_id = self._queues[lane].pop(0)
            try:
                self._run(job_id, lane)
            except Exception as e:  # the runner thread must outlive any one job
                self._update(
                    job_id, status="failed", finished=_now(), error=f"{type(e).__name__}: {e}"
                )
            self.prune()

    def _command(self, job_id: str, lane: str) -> list[str]:
        cmd = [
            self.python,
            "-m",
            "experiments.service.jobrun",
            str(self.folder(job_id)),
            "--workers",
            str(self.workers[lane]),
            "--parent",
            str(os.getpid()),
            "--executor",
            self.executor,
            "--max-bytes",
            str(self.limits.max_job_bytes),
        ]
        return cmd + (["--scheduler", self.scheduler] if self.scheduler else [])

    def _run(self, job_id: str, lane: str) -> None:
        folder = self.folder(job_id)
        env = dict(os.environ)
        env.pop("GATEPLAN_PLUGINS", None)
        if self.plugins:
            env["GATEPLAN_PLUGINS"] = ",".join(self.plugins)
        with self._lock:
            if self._stopping:
                return
            started = self._read(job_id).get("started") or _now()
            self._update(job_id, status="running", started=started)
            proc = subprocess.Popen(
                self._command(job_id, lane),
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env=env,
                cwd=folder,
            )
            self._procs[job_id] = proc
        _drain(proc.stdout, folder / "job.log", LOG_CAP)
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
                    error=self._why(job_id, code),
                )

    def _why(self, job_id: str, code: int) -> str:
        """The failure in words: the signal that killed the runner, or its last lines."""
        hint = f"; POST /api/jobs/{job_id}/resume finishes it (saved runs are kept)"
        if code < 0:
            return f"the job runner was killed by {signal_name(code)} (exit {code}){hint}"
        tail = _tail(self.folder(job_id) / "job.log")
        return (tail or f"the job runner exited with code {code}") + hint

    def close(self, timeout: float = 20.0) -> None:
        """Stop the runners; a running job is stopped cleanly (saved runs kept) and queued."""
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
        for t in self._threads:
            t.join(5)

    # -- results -------------------------------------------------------------------------
    def out(self, job_id: str) -> Path:
        return self.folder(job_id) / "out"

    def files(self, job_id: str) -> list[str]:
        """The job's downloadable files (the sweep's or race's outputs, paths relative)."""
        out = self.out(job_id)
        if not out.is_dir():
            return []
        names = []
        for p in sorted(out.rglob("*")):
            rel = p.relative_to(out)
            if (
                p.is_file()
                and not p.is_symlink()
                and not any(part.startswith(".") for part in rel.parts)
                and rel.parts[0] not in ("runs.d", "work")
                and rel.as_posix() != "sweep.json"
            ):
                names.append(rel.as_posix())
        return names

    def file(self, job_id: str, name: str) -> Path:
        if name not in self.files(job_id):
            raise KeyError(name)
        return self.out(job_id) / name

    def results(self, job_id: str) -> dict:
        """Every run and leg of the job (parsed here, for one job, off the event loop)."""
        from experiments.service.summary import job_results

        return job_results(self.out(job_id), self.get(job_id)["kind"], self.files(job_id))

    # -- limits --------------------------------------------------------------------------
    def prune(self) -> list[str]:
        """Delete finished jobs past the age limit, then the oldest beyond count and size."""
        jobs = self.jobs()
        finished = sorted((j for j in jobs if j["status"] in TERMINAL), key=lambda j: j["created"])
        removed = []
        now = time.time()
        count = len(jobs)
        total = sum(j["bytes"] for j in jobs)
        for j in finished:
            old = now - j["created"] > self.limits.max_age_s
            if old or count > self.limits.max_jobs or total > self.limits.max_bytes:
                shutil.rmtree(self.folder(j["id"]), ignore_errors=True)
                self._cache.pop(j["id"], None)
                removed.append(j["id"])
                count -= 1
                total -= j["bytes"]
        return removed


def _drain(pipe, path: Path, cap: int) -> None:
    """Copy the runner's output into job.log, keeping the first `cap` bytes (and the count)."""
    kept = dropped = 0
    with open(path, "ab") as log:
        for chunk in iter(lambda: pipe.read1(65536), b""):
            room = max(0, cap - kept)
            log.write(chunk[:room])
            kept += min(room, len(chunk))
            dropped += max(0, len(chunk) - room)
            log.flush()
        if dropped:
            log.write(f"\n[{dropped} more bytes of output not kept]\n".encode())
    pipe.close()


def _tail(path: Path) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    lines = [line for line in lines if line.strip()]
    return "\n".join(lines[-5:]).replace(str(path.parent), "<job>")


def lane_of(uses_line: bool) -> str:
    return "line" if uses_line else "plan"


def job_name(value: Any, default: str) -> str:
    return value if isinstance(value, str) and value else default
