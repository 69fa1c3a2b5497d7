"""What the server offers: its health, the registered planners, the shipped tracks."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Response

from experiments.service import ops
from experiments.service.errors import responses
from experiments.service.state import ServiceDep

router = APIRouter(prefix="/api", tags=["meta"], responses=responses(401))


@router.get("/health")
async def health(svc: ServiceDep) -> dict:
    """The server is up; its version, workers, requests in progress, crashes and timeouts."""
    return svc.health()


@router.get("/planners", responses=responses(429, 500, 503, 504))
async def planners(svc: ServiceDep) -> Response:
    """Every planner registered in the workers (available or not, and why), its parameters
    with types, defaults and bounds, and its colour (the same in the page, the reports and the
    plots)."""
    return Response(await svc.run("planners", {}), media_type="application/json")


@router.get("/tracks")
async def tracks() -> list[dict]:
    """The shipped tracks: name, title, format, gates, poles, and which is the default."""
    return await asyncio.to_thread(ops.list_tracks)
