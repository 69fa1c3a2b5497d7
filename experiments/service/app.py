"""The FastAPI app: the routers of each resource, the bearer token as a security dependency,
the one error shape, the body limit. Transport only: the work is in `ops` (in worker
processes, `pool`) and in the job store (`jobs`, run by `jobrun`)."""

from __future__ import annotations

from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI

from experiments.service import errors
from experiments.service.auth import require_token
from experiments.service.routes import jobs, meta, pages, plans
from experiments.service.state import Service, ServiceOptions

__all__ = ["ServiceOptions", "create_app"]


def create_app(options: ServiceOptions | None = None) -> FastAPI:
    """The service for these options; its workers and job runners start with the app."""
    svc = Service(options or ServiceOptions(), _version())

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        await svc.start()
        try:
            yield
        finally:
            await svc.close()

    app = FastAPI(
        title="gateplan",
        version=svc.version,
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        description="Plan, compare and fly quadrotor paths through racing gates. Every error "
        'is {"error": one line, "where": the key path, "problems": every one}.',
    )
    app.state.service = svc
    auth = [Depends(require_token)] if svc.options.token else []
    for router in (meta.router, plans.router, jobs.router):
        app.include_router(router, dependencies=auth)
    app.include_router(pages.router)
    errors.install(app)
    errors.truthful_schema(app)
    app.add_middleware(errors.BodyLimit, limit=errors.MAX_BODY)
    return app


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("gateplan")
    except PackageNotFoundError:
        return "unknown"
