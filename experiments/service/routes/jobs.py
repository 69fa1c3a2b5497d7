"""Jobs: a comparison (a sweep config) or a race, run apart from the server and kept on disk.

Every file read and write happens off the event loop; listing reads each job's small index
only (never its runs), and event streams poll that index, so many open streams cost little.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Annotated

from fastapi import APIRouter, Body, Query
from fastapi import Path as PathParam
from fastapi.responses import FileResponse, Response, StreamingResponse

from experiments.service import models
from experiments.service.errors import ApiError, responses
from experiments.service.jobs import JobBusy, NotResumable
from experiments.service.state import Service, ServiceDep
from experiments.service.submit import prepare_bench, prepare_race

router = APIRouter(prefix="/api/jobs", tags=["jobs"], responses=responses(401, 422))
JobId = Annotated[
    str, PathParam(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="job id")
]
FILE_TYPES = (
    "text/html",
    "text/csv",
    "text/markdown",
    "text/plain",
    "image/png",
    "application/json",
    "application/octet-stream",
)


class EventStream(StreamingResponse):
    media_type = "text/event-stream"


def _url(job: dict) -> dict:
    return {**job, "url": f"/api/jobs/{job['id']}"}


async def _job(svc: Service, job_id: str) -> dict:
    try:
        return await asyncio.to_thread(svc.store.get, job_id)
    except KeyError:
        raise ApiError(404, f"no job {job_id!r}", "job_id") from None


@router.post("", status_code=202, responses=responses(400, 413, 429, 500, 503, 504))
async def submit(req: Annotated[models.JobRequest, Body()], svc: ServiceDep) -> dict:
    """Start a comparison (`kind: bench`, a sweep config as `gateplan bench` reads) or a race
    (`kind: race`, as `gateplan race`). The whole request is checked first (every track
    loaded, every planner and parameter resolved, runs counted over every axis): 422 names
    each problem; 429 when the queue is full."""
    store = svc.store
    if isinstance(req, models.RaceJob):
        svc.capped(req)
    try:
        job_id = store.reserve()
    except JobBusy as e:
        raise ApiError(429, str(e)) from None
    folder = store.folder(job_id) / "input"
    try:
        if isinstance(req, models.BenchJob):
            name, lane, total = await asyncio.to_thread(
                prepare_bench, folder, req.config, dict(req.tracks), store.limits
            )
            request = json.loads((folder / "request.json").read_text())
            check = {"kind": "bench", "folder": str(folder), "settings": request["settings"]}
        else:
            name, lane, total = await asyncio.to_thread(prepare_race, folder, req)
            track = json.loads((folder / "request.json").read_text())["track"]
            check = {
                "kind": "race",
                "folder": str(folder),
                "track": track,
                "planner": req.planner,
                "params": req.params,
                "approach": req.approach,
            }
        await svc.run("check_job", check)
    except BaseException:
        await asyncio.to_thread(store.discard, job_id)
        raise
    return _url(await asyncio.to_thread(store.enqueue, job_id, req.kind, name, lane, total))


@router.get("", responses=responses(404))
async def jobs(
    svc: ServiceDep,
    limit: Annotated[int, Query(ge=1, le=200, description="jobs per page")] = 50,
    before: Annotated[
        str | None,
        Query(max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="page after this job id"),
    ] = None,
) -> Response:
    """The jobs, newest first, `limit` at a time; `next` is the `before` of the next page."""

    def page() -> bytes:  # read and encoded off the event loop
        got = svc.store.page(limit, before)
        return json.dumps({"jobs": [_url(j) for j in got["jobs"]], "next": got["next"]}).encode()

    try:
        return Response(await asyncio.to_thread(page), media_type="application/json")
    except KeyError:
        raise ApiError(404, f"no job {before!r} to page from", "before") from None


@router.get("/{job_id}", responses=responses(404))
async def job(job_id: JobId, svc: ServiceDep) -> dict:
    """The job's index: status, runs done of total, failed, the summary per track x planner,
    the sweep's conditions when it measured them."""
    return _url(await _job(svc, job_id))


@router.delete("/{job_id}", responses=responses(404))
async def cancel(job_id: JobId, svc: ServiceDep) -> dict:
    """Cancel a queued or running job (saved runs are kept; `resume` finishes it)."""
    await _job(svc, job_id)
    return _url(await asyncio.to_thread(svc.store.cancel, job_id))


@router.post("/{job_id}/resume", responses=responses(404, 409, 429))
async def resume(job_id: JobId, svc: ServiceDep) -> dict:
    """Queue a failed or cancelled job again: the runs it saved are kept, not repeated."""
    await _job(svc, job_id)
    try:
        return _url(await asyncio.to_thread(svc.store.resume, job_id))
    except NotResumable as e:
        raise ApiError(409, str(e), "job_id") from None
    except JobBusy as e:
        raise ApiError(429, str(e)) from None


@router.get(
    "/{job_id}/events",
    response_class=EventStream,
    responses={
        200: {
            "description": "server-sent events: `progress` on every change, then `end`",
            "content": {"text/event-stream": {"schema": {"type": "string"}}},
        },
        **responses(404, 429),
    },
)
async def events(job_id: JobId, svc: ServiceDep) -> EventStream:
    """Server-sent events: `progress` whenever status or runs done change, then `end`."""
    await _job(svc, job_id)
    if svc.streams >= svc.options.max_streams:
        raise ApiError(429, f"{svc.streams} event streams are open; poll GET /api/jobs/{{id}}")
    svc.streams += 1

    async def stream():
        last = None
        try:
            while True:
                try:
                    j = await asyncio.to_thread(svc.store.get, job_id)
                except KeyError:
                    return
                now = {k: j[k] for k in ("id", "status", "done", "total", "failed")}
                if now != last:
                    yield f"event: progress\ndata: {json.dumps(now)}\n\n"
                    last = now
                if j["status"] in ("done", "failed", "cancelled"):
                    yield f"event: end\ndata: {json.dumps(now)}\n\n"
                    return
                await asyncio.sleep(0.5)
        finally:
            svc.streams -= 1

    return EventStream(stream(), headers={"Cache-Control": "no-cache"})


@router.get("/{job_id}/results", responses=responses(404))
async def results(job_id: JobId, svc: ServiceDep) -> dict:
    """Every run and leg, the summary per track x planner, the conditions, the files."""
    job = await _job(svc, job_id)
    return {**_url(job), **await asyncio.to_thread(svc.store.results, job_id)}


@router.get(
    "/{job_id}/files/{name:path}",
    response_class=FileResponse,
    responses={
        200: {"description": "the file", "content": {t: {} for t in FILE_TYPES}},
        **responses(404),
    },
)
async def file(job_id: JobId, name: str, svc: ServiceDep) -> FileResponse:
    """One of the job's files (`results` lists them): report.html, runs.csv, plots, ..."""
    await _job(svc, job_id)
    try:
        path = await asyncio.to_thread(svc.store.file, job_id, name)
    except KeyError:
        raise ApiError(404, f"job {job_id} has no file {name[:200]!r}", "name") from None
    return FileResponse(path, filename=Path(name).name, media_type=_media(name))


def _media(name: str) -> str:
    suffix = Path(name).suffix.lower()
    return {
        ".html": "text/html",
        ".csv": "text/csv",
        ".md": "text/markdown",
        ".log": "text/plain",
        ".txt": "text/plain",
        ".png": "image/png",
        ".json": "application/json",
    }.get(suffix, "application/octet-stream")
