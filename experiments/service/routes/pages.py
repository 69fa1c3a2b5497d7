"""The browser page, the API docs page and their static files (outside the schema)."""

from __future__ import annotations

from importlib import resources

from fastapi import APIRouter
from fastapi.responses import FileResponse, HTMLResponse

from experiments.service.errors import ApiError

router = APIRouter(include_in_schema=False)
MEDIA = {"js": "text/javascript", "css": "text/css", "html": "text/html"}


def _static(name: str) -> str:
    return resources.files("experiments.service").joinpath("static", name).read_text("utf-8")


@router.get("/", response_class=HTMLResponse)
async def page() -> HTMLResponse:
    return HTMLResponse(_static("index.html"))


@router.get("/docs", response_class=HTMLResponse)
async def docs() -> HTMLResponse:
    return HTMLResponse(_static("docs.html"))


@router.get("/static/{name}")
async def static(name: str) -> FileResponse:
    folder = resources.files("experiments.service").joinpath("static")
    if name not in {p.name for p in folder.iterdir()}:
        raise ApiError(404, f"no static file {name[:80]!r}", "name")
    return FileResponse(str(folder.joinpath(name)), media_type=MEDIA.get(name.rsplit(".")[-1]))
