"""Run one `RunSpec` in a process of its own, and turn whatever happens into a record.

Why a process per run: OMPL's random generator is process-global, `solve()` holds the GIL, and
a planner may segfault. A crash (signal or non-zero exit), a hang past the timeout (the process
is killed) or an exception each become a failure record with the reason; the caller goes on.

Two ways to get the process:
- `forkserver` (the local executor): children fork from a server that has already imported
  NumPy, OMPL and the planners, so each run costs a fork, not an interpreter start.
- `subprocess` (the Dask executor, and anywhere a daemonic process cannot have children):
  `python -m experiments.bench.worker SPEC RESULT`.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import multiprocessing.connection
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from experiments.bench.child import child_setup
from experiments.bench.spec import RunSpec
from experiments.bench.worker import failure_record, run_and_write
from experiments.outputs import write_json

PRELOAD = [
    "numpy",
    "scipy.spatial",
    "ompl.base",
    "ompl.geometric",
    "ompl.util",
    "collision",
    "experiments.tracks",
    "planners.problem",
    "planners.registry",
    "planners.race",
    "experiments.pipeline",
    "experiments.bench.worker",
    "experiments.bench.isolation",
    "experiments.bench.preload",  # last: loads the compiled code and OMPL once for all runs
]
_CTX_LOCK = threading.Lock()
_CTX = None
# multiprocessing's Process is not thread-safe: start() polls every other child (its
# `_cleanup()`), and a poll reads the child's exit status from the forkserver's pipe. Two
# threads reading one status: the first gets it, the second meets EOF and records 255. So
# every call that may read a status takes this lock, and waiting is done on the sentinel.
_PROC_LOCK = threading.Lock()


def _forkserver_child(spec_dict: dict, result_path: str, log_path: str | None) -> None:
    child_setup(log_path)
    run_and_write(RunSpec.from_dict(spec_dict), result_path)
    os._exit(0)  # skip interpreter teardown: some OMPL planners crash in their destructors


ONE_THREAD = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def one_thread_env(env: dict) -> dict:
    """A run is one process on one core: no BLAS thread pools fighting the other workers."""
    for k in ONE_THREAD:
        env.setdefault(k, "1")
    return env


def forkserver_context():
    global _CTX
    with _CTX_LOCK:
        if _CTX is None:
            one_thread_env(os.environ)  # inherited by the server started next, and its runs
            ctx = mp.get_context("forkserver")
            ctx.set_forkserver_preload(PRELOAD)
            _CTX = ctx
    return _CTX


def start_process(proc) -> None:
    """`proc.start()`, safe beside other threads' processes."""
    with _PROC_LOCK:
        proc.start()


# The longest single wait handed to select/poll (they take milliseconds in a C int, and a
# run_timeout of 3e6 s overflowed it); longer timeouts are waited out in slices of this.
WAIT_SLICE_S = 3600.0


def wait_slices(timeout: float | None):
    """The waits making up `timeout` seconds (None: forever), each at most WAIT_SLICE_S."""
    if timeout is None or not math.isfinite(timeout):
        while True:
            yield WAIT_SLICE_S
    deadline = time.monotonic() + max(0.0, timeout)
    while True:
        left = deadline - time.monotonic()
        if left <= 0:
            return
        yield min(left, WAIT_SLICE_S)


def wait_process(proc, timeout: float | None) -> int | None:
    """Wait up to `timeout` s (any size; None: until it ends) for `proc` to end; its exit code
    (-signal if killed), or None while it still runs. Safe beside other threads' processes."""
    for piece in wait_slices(timeout):
        if mp.connection.wait([proc.sentinel], piece):
            break
    with _PROC_LOCK:
        return proc.exitcode


def close_process(proc) -> None:
    """Release an ended process's file descriptors (a running one is left alone)."""
    with _PROC_LOCK:
        if proc.exitcode is not None:
            proc.close()


class LiveProcesses:
    """The runs' processes in flight, so an interrupt can kill them all at once."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._procs: set = set()
        self.stopping = False

    def add(self, proc) -> bool:
        with self._lock:
            if self.stopping:
                return False
            self._procs.add(proc)
            return True

    def discard(self, proc) -> None:
        with self._lock:
            self._procs.discard(proc)

    def kill_all(self) -> None:
        with self._lock:
            self.stopping = True
            procs = list(self._procs)
        for p in procs:
            try:
                p.kill()
            except (OSError, ValueError, AttributeError):
                pass


class Interrupted(Exception):
    """The sweep is stopping: this run's result must not be recorded."""


def log_tail(log_path: str | None, limit: int = 300) -> str:
    if not log_path or not os.path.exists(log_path):
        return ""
    with open(log_path, "rb") as f:
        f.seek(max(0, os.path.getsize(log_path) - 4096))
        lines = [ln.strip() for ln in f.read().decode("utf-8", "replace").splitlines()]
    lines = [ln for ln in lines if ln]
    return lines[-1][:limit] if lines else ""


def classify(
    spec: RunSpec,
    code: int | None,
    timed_out: bool,
    result_path: str,
    log_path: str | None,
    elapsed: float,
) -> dict:
    """The record of a finished process: its own, or a failure saying what happened."""
    if timed_out:
        return failure_record(spec, f"timeout: killed after {spec.timeout:g} s", elapsed)
    # A result file is written (atomically) only when the run finished, so it wins over the
    # exit code (a planner that crashes in its destructor after the result is still a result).
    if os.path.exists(result_path):
        try:
            record = json.loads(Path(result_path).read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            record = failure_record(spec, f"unreadable result: {e}", elapsed)
        record["run"]["elapsed_s"] = elapsed
        return record
    if code is not None and code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        reason = f"crashed: killed by {name}"
    elif code:
        reason = f"crashed: exit code {code}"
    else:
        reason = "crashed: the worker exited without a result"
    tail = log_tail(log_path)
    return failure_record(spec, f"{reason} (last output: {tail})" if tail else reason, elapsed)


def run_in_forkserver(
    spec: RunSpec, work_dir: str, log_path: str | None, live: LiveProcesses
) -> dict:
    ctx = forkserver_context()
    result_path = os.path.join(work_dir, f"{spec.run_id}.{os.getpid()}.{time.time_ns()}.json")
    t0 = time.perf_counter()
    proc = ctx.Process(
        target=_forkserver_child,
        args=(spec.to_dict(), result_path, log_path),
        name=f"gateplan-run-{spec.run_id}",
    )
    if not live.add(proc):
        raise Interrupted
    started = False
    try:
        start_process(proc)
        started = True
        code = wait_process(proc, spec.timeout)
        timed_out = code is None
        if timed_out:
            proc.kill()
            code = wait_process(proc, None)
        if live.stopping:
            raise Interrupted
        return classify(spec, code, timed_out, result_path, log_path, time.perf_counter() - t0)
    finally:
        live.discard(proc)
        if os.path.exists(result_path):
            os.unlink(result_path)
        if started:
            close_process(proc)


def run_in_subprocess(
    spec: RunSpec,
    work_dir: str | None = None,
    log_path: str | None = None,
    live: LiveProcesses | None = None,
) -> dict:
    """A fresh interpreter per run: `python -m experiments.bench.worker SPEC RESULT`."""
    own_dir = work_dir is None
    work_dir = work_dir or tempfile.mkdtemp(prefix="gateplan-run-")
    stem = os.path.join(work_dir, f"{spec.run_id}.{os.getpid()}.{time.time_ns()}")
    spec_path, result_path = stem + ".spec.json", stem + ".json"
    log_path = log_path or stem + ".log"
    write_json(spec_path, spec.to_dict(), indent=None)
    env = one_thread_env(dict(os.environ))
    # gateplan's own folder, so the worker runs this very code (not the current directory:
    # plugins come as module names or absolute paths, never from where the sweep was started)
    root = str(Path(__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join(p for p in [root, env.get("PYTHONPATH", "")] if p)
    t0 = time.perf_counter()
    with open(log_path, "wb") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "experiments.bench.worker", spec_path, result_path],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
        )
    if live is not None and not live.add(proc):
        proc.kill()
        proc.wait()
        raise Interrupted
    try:
        timed_out = True
        for piece in wait_slices(spec.timeout):
            try:
                proc.wait(piece)
                timed_out = False
                break
            except subprocess.TimeoutExpired:
                continue
        if timed_out:
            proc.kill()
            proc.wait()
        if live is not None and live.stopping:
            raise Interrupted
        return classify(
            spec, proc.returncode, timed_out, result_path, log_path, time.perf_counter() - t0
        )
    finally:
        if live is not None:
            live.discard(proc)
        for p in (spec_path, result_path) + ((log_path,) if own_dir else ()):
            if os.path.exists(p):
                os.unlink(p)
        if own_dir and not os.listdir(work_dir):
            os.rmdir(work_dir)


def dask_task(spec_dict: dict) -> dict:
    """What a Dask worker runs: the run in a process of its own, so a segfault kills only that.
    A forkserver of the worker's own when the worker may have children (our LocalCluster
    starts non-daemonic workers), else a fresh interpreter. The run's output comes back with
    the record, as the worker's disk may be far away."""
    spec = RunSpec.from_dict(spec_dict)
    work_dir = tempfile.mkdtemp(prefix="gateplan-dask-")
    log_path = os.path.join(work_dir, f"{spec.run_id}.log")
    try:
        if mp.current_process().daemon:
            record = run_in_subprocess(spec, work_dir, log_path)
        else:
            record = run_in_forkserver(spec, work_dir, log_path, LiveProcesses())
        log = Path(log_path)
        record["log"] = log.read_text("utf-8", "replace")[-20000:] if log.exists() else ""
        return record
    finally:
        for p in Path(work_dir).iterdir():
            p.unlink()
        os.rmdir(work_dir)
