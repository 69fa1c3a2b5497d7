"""What the routes share: the options, the two worker pools (plans; racing lines apart, so a
plan never queues behind minutes of IPOPT), the job store, and the one mapping of a pool's
failures to status codes.
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass, field
from typing import Annotated

from fastapi import Depends, Request

from experiments.service import models
from experiments.service.errors import ApiError, request_error
from experiments.service.jobs import JobLimits, JobStore
from experiments.service.ops import RequestError
from experiments.service.pool import Busy, InternalError, Timeout, WorkerCrashed, WorkerPool

LINE_NICE = 10


@dataclass(frozen=True)
class ServiceOptions:
    token: str | None = None
    workers: int = 2  # plan worker processes, and each comparison job's run processes
    line_workers: int = 1  # racing-line worker processes, and each racing-line job's
    jobs_dir: str = "gateplan-jobs"  # resolved against the folder the server starts in
    max_queue: int = 32  # requests waiting beyond the busy workers of a pool -> 429
    max_iterations: int = 1_000_000  # per leg -> 422 beyond
    max_time_limit: float = 10.0  # s per leg -> 422 beyond
    plan_timeout: float = 120.0  # s per request -> 504 beyond (the worker is replaced)
    max_streams: int = 64  # open event streams -> 429 beyond
    job_limits: JobLimits = field(default_factory=JobLimits)
    executor: str = "local"  # jobs: "local" processes or "dask" (as `gateplan bench`)
    scheduler: str | None = None  # a Dask scheduler address (default: a LocalCluster)
    # Planner plugin modules imported by the workers. `gateplan serve` never sets this and no
    # request can: only code that builds the app itself (the tests' launcher) may.
    plugins: tuple[str, ...] = ()


class Service:
    def __init__(self, options: ServiceOptions, version: str) -> None:
        o = self.options = options
        self.version = version
        self.plans = WorkerPool(o.workers, o.max_queue, o.plugins)
        # racing lines at a lower CPU priority: minutes of IPOPT must not slow the plans
        self.lines = WorkerPool(o.line_workers, o.max_queue, o.plugins, nice=LINE_NICE)
        self.store = JobStore(
            o.jobs_dir,
            o.workers,
            o.job_limits,
            o.plugins,
            executor=o.executor,
            scheduler=o.scheduler,
            line_workers=o.line_workers,
        )
        self.streams = 0

    async def start(self) -> None:
        loop = asyncio.get_running_loop()
        await asyncio.gather(
            loop.run_in_executor(None, self.plans.start),
            loop.run_in_executor(None, self.lines.start),
        )
        await loop.run_in_executor(None, self.store.start)

    async def close(self) -> None:
        await asyncio.get_running_loop().run_in_executor(None, self.store.close)
        self.plans.close()
        self.lines.close()

    def pool_for(self, op: str, req: dict) -> WorkerPool:
        return self.lines if req.get("method") == "time-optimal" else self.plans

    async def run(self, op: str, req: dict) -> bytes:
        """The operation's JSON answer from a worker, or the ApiError its failure means."""
        try:
            return await self.pool_for(op, req).run(op, req, self.options.plan_timeout)
        except RequestError as e:
            raise request_error(e) from None
        except Busy as e:
            raise ApiError(429, str(e)) from None
        except WorkerCrashed as e:
            raise ApiError(500, str(e)) from None
        except Timeout as e:
            hint = (
                " (the time-optimal racing line takes minutes on a large track; the spline "
                "takes milliseconds)"
                if req.get("method") == "time-optimal"
                else ""
            )
            raise ApiError(504, f"{e}{hint}") from None
        except InternalError as e:
            raise ApiError(500, f"internal error: {e}") from None
        except asyncio.CancelledError:  # the server is stopping: an answer, not a traceback
            raise ApiError(503, "the server is stopping; try again when it is back") from None

    async def run_json(self, op: str, req: dict):
        return json.loads(await self.run(op, req))

    def capped(self, req: models.PlanRequest) -> dict:
        """The request as a dict, its budgets within this server's caps (422 otherwise)."""
        o = self.options
        if req.iterations is not None and req.iterations > o.max_iterations:
            raise ApiError(
                422, f"iterations: at most {o.max_iterations} per leg on this server", "iterations"
            )
        if req.time_limit is not None and req.time_limit > o.max_time_limit:
            raise ApiError(
                422,
                f"time_limit: at most {o.max_time_limit:g} s per leg on this server",
                "time_limit",
            )
        return req.model_dump()

    def health(self) -> dict:
        return {
            "status": "ok",
            "version": self.version,
            "workers": self.options.workers,
            "line_workers": self.options.line_workers,
            "pending": self.plans.pending,
            "line_pending": self.lines.pending,
            "crashes": self.plans.crashes + self.lines.crashes,
            "timeouts": self.plans.timeouts + self.lines.timeouts,
            "replaced_idle": self.plans.deaths + self.lines.deaths,
            "streams": self.streams,
        }


def service(request: Request) -> Service:
    """The dependency every route takes."""
    return request.app.state.service


ServiceDep = Annotated[Service, Depends(service)]
