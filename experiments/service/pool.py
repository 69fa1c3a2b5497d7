"""Worker processes that run operations, so a planner that crashes or hangs costs one request.

Each worker is a process of its own (spawned, so it shares nothing with the server), warmed
once (planners, OMPL and the shipped tracks loaded), and answers one request at a time over a
pipe. A request waits for an idle worker; more than `max_queue` waiting is refused (`Busy`,
HTTP 429). An idle worker is checked alive before it is handed a request (one killed while
idle is replaced and the request goes to the next). A worker that dies while working (a
signal, `os._exit`) fails that request with the reason (`WorkerCrashed`, 500) and one that
exceeds the request's timeout is killed (`Timeout`, 504); either way a fresh worker takes its
place and the server carries on.
"""

from __future__ import annotations

import asyncio
import multiprocessing as mp
import multiprocessing.connection
import os
import queue
import signal
import threading
import time
from concurrent.futures import ThreadPoolExecutor

from experiments.bench.isolation import start_process, wait_process
from experiments.service.ops import RequestError

_STOP = object()


class Busy(Exception):
    """Every worker is busy and the queue is full."""


class WorkerCrashed(Exception):
    """The worker process died while working on the request."""


class Timeout(Exception):
    """The request ran past its timeout; its worker was killed."""


class InternalError(Exception):
    """An unexpected exception in the operation (a bug, not the user's input)."""


def _worker_main(conn, plugins: tuple[str, ...], nice: int = 0) -> None:
    """The worker's loop: receive (operation, request), send back ('ok', result) or an error."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the server stops us; Ctrl-C is its business
    if nice:  # heavy work (racing lines) yields the CPU to the plans
        os.nice(nice)
    from experiments.bench.child import set_parent_death_signal
    from planners.errors import GateplanError

    set_parent_death_signal()
    import resource

    try:  # a crashing planner is a 500, not a core file (whose writing would delay the answer)
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    except (ValueError, OSError):
        pass
    from experiments.service import ops

    if plugins:  # only a test launcher passes these (see experiments.service.app.ServiceOptions)
        import importlib

        for module in plugins:
            importlib.import_module(module)
    ops.planners_op()  # imports OMPL and the planners once
    for name in ops.shipped_track_files():
        try:
            ops.load_request_track(track_name=name)
        except GateplanError:
            pass
    conn.send(("ready",))
    while True:
        try:
            op, req = conn.recv()
        except EOFError:
            return
        try:
            conn.send(("ok", ops.to_json(ops.OPERATIONS[op](req))))
        except RequestError as e:
            conn.send(("user", e.lines, e.where))
        except GateplanError as e:
            conn.send(("user", e.lines, ""))
        except Exception as e:  # reported as 500 with the reason; the worker lives on
            conn.send(("internal", f"{type(e).__name__}: {e}"))


class _Worker:
    def __init__(self, ctx, plugins: tuple[str, ...], nice: int = 0) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(
            target=_worker_main,
            args=(child, plugins, nice),
            daemon=True,
            name="gateplan-plan-worker",
        )
        start_process(self.proc)
        child.close()

    def wait_ready(self, timeout: float) -> bool:
        try:
            ready = mp.connection.wait([self.conn, self.proc.sentinel], timeout)
            return self.conn in ready and self.conn.recv() == ("ready",)
        except (EOFError, OSError):  # it died, or the pool closed meanwhile
            return False

    def alive(self) -> bool:
        return wait_process(self.proc, 0) is None

    def kill(self) -> None:
        if self.alive():
            self.proc.kill()
        wait_process(self.proc, 5)
        self.conn.close()


def _death(proc) -> str:
    deadline = time.monotonic() + 5
    code = wait_process(proc, 5)
    while code is None and time.monotonic() < deadline:  # its pipes close just before it is
        time.sleep(0.01)  # reapable
        code = wait_process(proc, 0)
    if code is not None and code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class WorkerPool:
    def __init__(
        self,
        size: int,
        max_queue: int = 32,
        plugins: tuple[str, ...] = (),
        start_timeout: float = 120.0,
        nice: int = 0,
    ) -> None:
        self.size = size
        self.nice = nice  # added to the workers' niceness (a lower CPU priority)
        self.max_queue = max_queue
        self.plugins = tuple(plugins)
        self.start_timeout = start_timeout
        self._ctx = mp.get_context("spawn")
        self._idle: queue.Queue[_Worker] = queue.Queue()
        self._all: set[_Worker] = set()
        self._lock = threading.Lock()
        self._pending = 0
        self._threads = ThreadPoolExecutor(
            max_workers=size + max_queue, thread_name_prefix="gateplan-pool"
        )
        self.crashes = 0
        self.timeouts = 0
        self.deaths = 0  # idle workers found dead (and replaced) before a request
        self._spawn_q: queue.Queue = queue.Queue()
        self._spawner = threading.Thread(
            target=self._spawn_loop, name="gateplan-spawner", daemon=True
        )
        self._ready = threading.Condition()
        self._started = 0
        self._failed = ""
        self._closing = False

    def start(self) -> None:
        """Start the workers; returns when all are warm."""
        self._spawner.start()
        for _ in range(self.size):
            self._spawn_q.put(None)
        deadline = time.monotonic() + self.start_timeout
        with self._ready:
            while self._started < self.size:
                if self._failed:
                    raise RuntimeError(f"a plan worker failed to start ({self._failed})")
                if not self._ready.wait(max(0.0, deadline - time.monotonic())):
                    raise RuntimeError("the plan workers did not start in time")

    def _spawn_loop(self) -> None:
        """Every worker is started from this one long-lived thread: the kernel's parent-death
        signal follows the *thread* that forked, so a short-lived thread would kill its
        worker the moment it ended."""
        while True:
            dead = self._spawn_q.get()
            if dead is _STOP:
                return
            if dead is not None:
                with self._lock:
                    self._all.discard(dead)
                dead.kill()
            if self._closing:
                return
            w = _Worker(self._ctx, self.plugins, self.nice)
            with self._lock:
                self._all.add(w)
            threading.Thread(target=self._await_ready, args=(w,), daemon=True).start()

    def _await_ready(self, w: _Worker) -> None:
        """The worker warms up (imports, tracks) while the spawner starts the next one."""
        if w.wait_ready(self.start_timeout):
            self._idle.put(w)
            with self._ready:
                self._started += 1
                self._ready.notify_all()
        else:
            with self._ready:
                self._failed = _death(w.proc)
                self._ready.notify_all()
            if not self._closing:
                self._spawn_q.put(w)  # try again rather than lose the slot

    def _replace(self, dead: _Worker) -> None:
        self._spawn_q.put(dead)

    @property
    def pending(self) -> int:
        return self._pending

    async def run(self, op: str, req: dict, timeout: float):
        """The operation's result as JSON bytes; raises RequestError, Busy, WorkerCrashed,
        Timeout or InternalError."""
        with self._lock:
            if self._pending >= self.size + self.max_queue:
                raise Busy(
                    f"{self._pending} requests in progress or queued "
                    f"({self.size} workers, queue of {self.max_queue}); try again later"
                )
            self._pending += 1
        try:
            loop = asyncio.get_running_loop()
            return await loop.run_in_executor(self._threads, self._run, op, req, timeout)
        finally:
            with self._lock:
                self._pending -= 1

    def _take(self) -> _Worker:
        """An idle worker that is alive: one found dead (killed while idle) is replaced and the
        next taken, so the request is served, not failed."""
        while True:
            w = self._idle.get()
            if w.alive():
                return w
            self.deaths += 1
            self._replace(w)

    def _run(self, op: str, req: dict, timeout: float):
        w = self._take()
        t0 = time.monotonic()
        try:
            w.conn.send((op, req))
            ready = mp.connection.wait([w.conn, w.proc.sentinel], timeout)
            if w.conn in ready:
                try:
                    answer = w.conn.recv()
                except (EOFError, OSError):
                    answer = None
            else:
                answer = None
        except (BrokenPipeError, OSError):
            answer = None
        if answer is None:
            if w.alive() and time.monotonic() - t0 >= timeout:
                self.timeouts += 1
                self._replace(w)
                raise Timeout(f"{op} took longer than {timeout:g} s; its worker was stopped")
            reason = _death(w.proc)
            self.crashes += 1
            self._replace(w)
            raise WorkerCrashed(f"the {op} worker process died ({reason}); the planner crashed")
        self._idle.put(w)
        kind = answer[0]
        if kind == "ok":
            return answer[1]
        if kind == "user":
            raise RequestError(answer[1], answer[2])
        raise InternalError(answer[1])

    def close(self) -> None:
        self._closing = True
        self._spawn_q.put(_STOP)
        with self._lock:
            workers = list(self._all)
        for w in workers:
            w.kill()
        self._threads.shutdown(wait=False, cancel_futures=True)
