"""The FastAPI app: transport only. Each endpoint checks caps, hands the request to a plan
worker (`pool`) or the job store (`jobs`) and turns library errors into
`{"error": ..., "where": ...}` with a 4xx/5xx code.
"""

from __future__ import annotations

import asyncio
import hmac
import json
import secrets
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated

from fastapi import Body, FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import (
    FileResponse,
    HTMLResponse,
    JSONResponse,
    Response,
    StreamingResponse,
)
from starlette.exceptions import HTTPException

from experiments.service import models, ops
from experiments.service.jobs import JobBusy, JobLimits, JobStore, parse_config_text
from experiments.service.pool import Busy, InternalError, Timeout, WorkerCrashed, WorkerPool
from planners.errors import InputError

MAX_BODY = 1024 * 1024
JSON = "application/json"


@dataclass(frozen=True)
class ServiceOptions:
    token: str | None = None
    workers: int = 2  # plan worker processes, and each job's run processes
    jobs_dir: str = "gateplan-jobs"
    max_queue: int = 32  # plan requests waiting beyond the busy workers -> 429
    max_iterations: int = 1_000_000  # per leg -> 422 beyond
    max_time_limit: float = 10.0  # s per leg -> 422 beyond
    plan_timeout: float = 120.0  # s per request -> 504 beyond (the worker is replaced)
    max_body: int = MAX_BODY  # bytes -> 413 beyond
    job_limits: JobLimits = field(default_factory=JobLimits)
    executor: str = "local"  # jobs: "local" processes or "dask" (as `gateplan bench`)
    scheduler: str | None = None  # a Dask scheduler address (default: a LocalCluster)
    # Planner plugin modules imported by the workers. `gateplan serve` never sets this and no
    # request can: only code that builds the app itself (the tests' launcher) may.
    plugins: tuple[str, ...] = ()


class ApiError(Exception):
    def __init__(self, status: int, message: str, where: str = "", problems=None) -> None:
        super().__init__(message)
        self.status, self.message, self.where = status, message, where
        self.problems = problems


def _where_of(line: str, base: str) -> str:
    """'track: gates[0].yaw: message' -> 'track.gates[0].yaw'."""
    parts = line.split(": ")
    if len(parts) >= 3 and " " not in parts[1]:
        return f"{base}.{parts[1]}" if base else parts[1]
    return base


def _request_error(e: ops.RequestError) -> ApiError:
    problems = [{"error": line, "where": _where_of(line, e.where)} for line in e.lines]
    return ApiError(422, e.lines[0], problems[0]["where"], problems)


class BodyLimit:
    """Refuse request bodies over `limit` bytes (413), declared or streamed."""

    def __init__(self, app, limit: int) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await _send_json(
                send, 413, {"error": f"request body over {self.limit} bytes", "where": ""}
            )
        seen = 0

        async def limited():
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge
            return message

        try:
            return await self.app(scope, limited, send)
        except _TooLarge:
            return await _send_json(
                send, 413, {"error": f"request body over {self.limit} bytes", "where": ""}
            )


class _TooLarge(Exception):
    pass


class BearerAuth:
    """With a token, every /api request needs `Authorization: Bearer <token>` (401 otherwise),
    compared in constant time."""

    def __init__(self, app, token: str | None) -> None:
        self.app = app
        self.token = token.encode() if token else None

    async def __call__(self, scope, receive, send):
        if self.token is None or scope["type"] != "http" or not scope["path"].startswith("/api"):
            return await self.app(scope, receive, send)
        got = dict(scope.get("headers") or []).get(b"authorization", b"")
        scheme, _, value = got.partition(b" ")
        if scheme.lower() == b"bearer" and hmac.compare_digest(value.strip(), self.token):
            return await self.app(scope, receive, send)
        return await _send_json(
            send,
            401,
            {"error": "missing or wrong bearer token", "where": "Authorization"},
            [(b"www-authenticate", b"Bearer")],
        )


async def _send_json(send, status: int, body: dict, headers=()) -> None:
    data = json.dumps(body).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(data)).encode()),
                *headers,
            ],
        }
    )
    await send({"type": "http.response.body", "body": data})


def _static(name: str) -> str:
    return resources.files("experiments.service").joinpath("static", name).read_text("utf-8")


def create_app(options: ServiceOptions | None = None) -> FastAPI:
    opts = options or ServiceOptions()
    pool = WorkerPool(opts.workers, opts.max_queue, opts.plugins)
    store = JobStore(
        opts.jobs_dir,
        opts.workers,
        opts.job_limits,
        opts.plugins,
        executor=opts.executor,
        scheduler=opts.scheduler,
    )

    @asynccontextmanager
    async def lifespan(app):
        await asyncio.get_running_loop().run_in_executor(None, pool.start)
        store.start()
        try:
            yield
        finally:
            await asyncio.get_running_loop().run_in_executor(None, store.close)
            pool.close()

    version = _version()

    app = FastAPI(
        title="gateplan",
        version=version,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        description="Plan, compare and fly quadrotor paths through "
        'racing gates. Errors: {"error": ..., "where": key path}.',
    )
    app.state.pool, app.state.store, app.state.options = pool, store, opts

    @app.exception_handler(ApiError)
    async def _api_error(request: Request, e: ApiError):
        body = {"error": e.message, "where": e.where}
        if e.problems:
            body["problems"] = e.problems
        return JSONResponse(body, status_code=e.status)

    @app.exception_handler(ops.RequestError)
    async def _bad_request(request: Request, e: ops.RequestError):
        return await _api_error(request, _request_error(e))

    @app.exception_handler(InputError)
    async def _bad_settings(request: Request, e: InputError):
        """A settings model built while reading the body (its errors are `ConfigError`s):
        the model's name leads each line; the key path follows it."""
        where = [_where_of(line, "") for line in e.lines]
        problems = [{"error": line, "where": w} for line, w in zip(e.lines, where, strict=True)]
        return JSONResponse({**problems[0], "problems": problems}, status_code=422)

    @app.exception_handler(JobBusy)
    async def _jobs_busy(request: Request, e: JobBusy):
        return await _api_error(request, ApiError(429, str(e)))

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, e: RequestValidationError):
        problems = []
        for err in e.errors():
            loc = [str(x) for x in err.get("loc", ()) if x != "body"]
            loc = (
                [x for x in loc if x not in ("bench", "race")]
                if loc[:1] in (["bench"], ["race"])
                else loc
            )
            where = ".".join(loc)
            problems.append(
                {"error": f"{where}: {err.get('msg')}" if where else err.get("msg"), "where": where}
            )
        first = problems[0] if problems else {"error": "invalid request", "where": ""}
        return JSONResponse({**first, "problems": problems}, status_code=422)

    @app.exception_handler(HTTPException)
    async def _http(request: Request, e: HTTPException):
        return JSONResponse({"error": str(e.detail), "where": ""}, status_code=e.status_code)

    async def run(op: str, req: dict):
        try:
            return await pool.run(op, req, opts.plan_timeout)
        except ops.RequestError as e:
            raise _request_error(e) from None
        except Busy as e:
            raise ApiError(429, str(e)) from None
        except WorkerCrashed as e:
            raise ApiError(500, str(e)) from None
        except Timeout as e:
            hint = (
                " (the time-optimal racing line takes minutes on a large track; the "
                "spline takes milliseconds)"
                if req.get("method") == "time-optimal"
                else ""
            )
            raise ApiError(504, f"{e}{hint}") from None
        except InternalError as e:
            raise ApiError(500, f"internal error: {e}") from None

    def capped(req: models.PlanRequest) -> dict:
        if req.iterations is not None and req.iterations > opts.max_iterations:
            raise ApiError(
                422,
                f"iterations: at most {opts.max_iterations} per leg on this server",
                "iterations",
            )
        if req.time_limit is not None and req.time_limit > opts.max_time_limit:
            raise ApiError(
                422,
                f"time_limit: at most {opts.max_time_limit:g} s per leg on this server",
                "time_limit",
            )
        return req.model_dump()

    @app.get("/api/health")
    async def health():
        return {
            "status": "ok",
            "version": version,
            "workers": opts.workers,
            "pending": pool.pending,
            "crashes": pool.crashes,
            "timeouts": pool.timeouts,
        }

    @app.get("/api/planners")
    async def planners():
        return await asyncio.get_running_loop().run_in_executor(None, ops.planners_op)

    @app.get("/api/tracks")
    async def tracks():
        return await asyncio.get_running_loop().run_in_executor(None, ops.list_tracks)

    @app.post("/api/validate")
    async def validate(req: models.ValidateRequest):
        return Response(await run("validate", req.model_dump()), media_type=JSON)

    @app.post("/api/plan")
    async def plan(req: models.PlanRequest):
        """Exactly the JSON `gateplan plan` writes for the same inputs (with `solved`)."""
        return Response(await run("plan", capped(req)), media_type=JSON)

    @app.post("/api/trajectory")
    async def trajectory(req: models.TrajectoryRequest):
        return Response(await run("trajectory", capped(req)), media_type=JSON)

    # -- jobs ----------------------------------------------------------------------------
    def job_or_404(job_id: str) -> dict:
        try:
            return store.get(job_id)
        except KeyError:
            raise ApiError(404, f"no job {job_id!r}", "id") from None

    def with_url(job: dict) -> dict:
        return {**job, "url": f"/api/jobs/{job['id']}"}

    @app.post("/api/jobs", status_code=202)
    async def submit(req: Annotated[models.JobRequest, Body()]):
        loop = asyncio.get_running_loop()
        if isinstance(req, models.BenchJob):  # parsed off the event loop: up to 256 KiB of
            config = await loop.run_in_executor(None, parse_config_text, req.config)  # TOML
            uploads = dict(req.tracks)
        else:
            capped(req)
            from experiments.service.jobs import race_config

            config = race_config(
                {**req.model_dump(), "flight": req.flight.model_dump(exclude_unset=True)}
            )
            uploads = {}
            if req.track is not None:
                uploads[config["bench"]["tracks"][0]] = req.track
        job_id, path = await loop.run_in_executor(None, store.prepare, req.kind, config, uploads)
        try:
            total = json.loads(await run("check_bench", {"config_path": path}))
        except BaseException:
            store.discard(job_id)
            raise
        return with_url(store.enqueue(job_id, req.kind, total))

    @app.get("/api/jobs")
    async def jobs():
        return [with_url(j) for j in store.jobs()]

    @app.get("/api/jobs/{job_id}")
    async def job(job_id: str):
        return with_url(job_or_404(job_id))

    @app.delete("/api/jobs/{job_id}")
    async def cancel(job_id: str):
        job_or_404(job_id)
        return with_url(
            await asyncio.get_running_loop().run_in_executor(None, store.cancel, job_id)
        )

    @app.get("/api/jobs/{job_id}/events")
    async def events(job_id: str):
        """Server-sent events: `progress` whenever status or runs done change, then `end`."""
        job_or_404(job_id)

        async def stream():
            last = None
            while True:
                try:
                    j = store.get(job_id)
                except KeyError:
                    return
                now = {k: j[k] for k in ("id", "status", "done", "total", "failed")}
                if now != last:
                    yield f"event: progress\ndata: {json.dumps(now)}\n\n"
                    last = now
                if j["status"] in ("done", "failed", "cancelled"):
                    yield f"event: end\ndata: {json.dumps(now)}\n\n"
                    return
                await asyncio.sleep(0.3)

        return StreamingResponse(
            stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache"}
        )

    @app.get("/api/jobs/{job_id}/results")
    async def results(job_id: str):
        job_or_404(job_id)
        return {
            **with_url(store.get(job_id)),
            **await asyncio.get_running_loop().run_in_executor(None, store.results, job_id),
        }

    @app.get("/api/jobs/{job_id}/files/{name:path}")
    async def file(job_id: str, name: str):
        job_or_404(job_id)
        try:
            path = store.file(job_id, name)
        except KeyError:
            raise ApiError(404, f"job {job_id} has no file {name!r}", "name") from None
        return FileResponse(path, filename=Path(name).name)

    # -- pages ---------------------------------------------------------------------------
    @app.get("/", response_class=HTMLResponse, include_in_schema=False)
    async def page():
        return HTMLResponse(_static("index.html"))

    @app.get("/docs", response_class=HTMLResponse, include_in_schema=False)
    async def docs():
        return HTMLResponse(_static("docs.html"))

    @app.get("/static/{name}", include_in_schema=False)
    async def static(name: str):
        folder = resources.files("experiments.service").joinpath("static")
        names = {p.name for p in folder.iterdir()}
        if name not in names:
            raise ApiError(404, f"no static file {name!r}", "name")
        media = {"js": "text/javascript", "css": "text/css"}.get(name.rsplit(".", 1)[-1])
        return FileResponse(str(folder.joinpath(name)), media_type=media)

    app.add_middleware(BodyLimit, limit=opts.max_body)
    app.add_middleware(BearerAuth, token=opts.token)
    return app


def _version() -> str:
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as package_version

    try:
        return package_version("gateplan")
    except PackageNotFoundError:
        return "unknown"


def new_token() -> str:
    return secrets.token_urlsafe(24)
