"""Answers computed by a worker at once: a track checked, a race path planned, a trajectory.
Racing-line trajectories go to their own pool, so plans never wait behind them."""

from __future__ import annotations

from fastapi import APIRouter, Response

from experiments.service import models
from experiments.service.errors import responses
from experiments.service.state import ServiceDep

router = APIRouter(
    prefix="/api", tags=["plans"], responses=responses(400, 401, 413, 422, 429, 500, 503, 504)
)
JSON = "application/json"


@router.post("/validate")
async def validate(req: models.ValidateRequest, svc: ServiceDep) -> Response:
    """The track's validation summary (the lines `gateplan validate` prints) and its geometry;
    422 with every problem of a bad track."""
    return Response(await svc.run("validate", req.model_dump()), media_type=JSON)


@router.post("/plan")
async def plan(req: models.PlanRequest, svc: ServiceDep) -> Response:
    """Exactly the JSON `gateplan plan` writes for the same inputs (with `solved`)."""
    return Response(await svc.run("plan", svc.capped(req)), media_type=JSON)


@router.post("/trajectory")
async def trajectory(req: models.TrajectoryRequest, svc: ServiceDep) -> Response:
    """The plan and its verified trajectory sampled at `rate` Hz: the method that ran, whether
    it fell back and why, the optimiser's status, the point-mass bound and the lap ratio. An
    answer of more than 100000 samples is refused (422) with the rate that fits."""
    return Response(await svc.run("trajectory", svc.capped(req)), media_type=JSON)
