"""Every error the service answers, in one shape (`{"error", "where", "problems"}`), the status
codes each kind of route documents in OpenAPI, and the body-size limit (413, declared or
streamed).
"""

from __future__ import annotations

import json

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException

from experiments.service.models import ErrorBody
from experiments.service.ops import RequestError
from planners.errors import InputError

MAX_BODY = 1024 * 1024


class ApiError(Exception):
    def __init__(
        self, status: int, message: str, where: str = "", problems=None, headers=None
    ) -> None:
        super().__init__(message)
        self.status, self.message, self.where = status, message, where
        self.problems, self.headers = problems, headers


def _doc(text: str) -> dict:
    return {"model": ErrorBody, "description": text}


# What each status means here; routes pick theirs (`responses(...)`).
DOCS = {
    400: _doc("the body is not JSON the server can read"),
    401: _doc("missing or wrong bearer token (`Authorization: Bearer TOKEN`)"),
    404: _doc("no such job or file"),
    409: _doc("the job is not in a state that allows this"),
    413: _doc("the request body is over 1 MiB"),
    422: _doc("a value is wrong: `where` is its key path, `problems` lists every one"),
    429: _doc("too many requests, jobs or event streams waiting: try again later"),
    500: _doc("the planner's worker process crashed (it is replaced) or an internal error"),
    503: _doc("the server is stopping"),
    504: _doc("the request ran past the server's timeout (its worker was stopped)"),
}


def responses(*codes: int) -> dict:
    return {c: DOCS[c] for c in codes}


def where_of(line: str, base: str) -> str:
    """'track: gates[0].yaw: message' -> 'track.gates[0].yaw'."""
    parts = line.split(": ")
    if len(parts) >= 3 and " " not in parts[1]:
        return f"{base}.{parts[1]}" if base else parts[1]
    return base


def request_error(e: RequestError) -> ApiError:
    problems = [{"error": line, "where": where_of(line, e.where)} for line in e.lines]
    return ApiError(422, e.lines[0], problems[0]["where"], problems)


def _body(e: ApiError) -> dict:
    body = {"error": e.message, "where": e.where}
    if e.problems:
        body["problems"] = e.problems
    return body


def _validation_problems(e: RequestValidationError) -> list[dict]:
    problems = []
    for err in e.errors():
        loc = [str(x) for x in err.get("loc", ()) if x != "body"]
        if loc[:1] in (["bench"], ["race"]):  # the job kind pydantic puts first
            loc = loc[1:]
        loc = [x for x in loc if not x.startswith("function-")]
        where = ".".join(loc)
        msg = str(err.get("msg", "invalid"))
        msg = msg.removeprefix("Value error, ")
        problems.append({"error": f"{where}: {msg}" if where else msg, "where": where})
    return problems or [{"error": "invalid request", "where": ""}]


def install(app: FastAPI) -> None:
    """The handlers that turn every error into the one shape."""

    @app.exception_handler(ApiError)
    async def _api(request: Request, e: ApiError):
        return JSONResponse(_body(e), status_code=e.status, headers=e.headers)

    @app.exception_handler(RequestError)
    async def _bad_request(request: Request, e: RequestError):
        return await _api(request, request_error(e))

    @app.exception_handler(InputError)
    async def _bad_settings(request: Request, e: InputError):
        """A settings model built from the body (its errors are `ConfigError`s)."""
        problems = [{"error": line, "where": where_of(line, "")} for line in e.lines]
        return JSONResponse({**problems[0], "problems": problems}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, e: RequestValidationError):
        problems = _validation_problems(e)
        return JSONResponse({**problems[0], "problems": problems}, status_code=422)

    @app.exception_handler(HTTPException)
    async def _http(request: Request, e: HTTPException):
        return JSONResponse(
            {"error": str(e.detail), "where": ""}, status_code=e.status_code, headers=e.headers
        )


ERROR_CONTENT = {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorBody"}}}


def truthful_schema(app: FastAPI) -> None:
    """`/openapi.json` as the answers are: every error in the one JSON shape (FastAPI would
    give an event stream's or a file's errors that route's media type, and 422 its own)."""
    from fastapi.openapi.utils import get_openapi

    def openapi() -> dict:
        if app.openapi_schema is None:
            schema = get_openapi(
                title=app.title,
                version=app.version,
                description=app.description,
                routes=app.routes,
            )
            for path in schema["paths"].values():
                for op in path.values():
                    for code, answer in op["responses"].items():
                        if code.isdigit() and int(code) >= 400:
                            answer["content"] = ERROR_CONTENT
            schemas = schema.get("components", {}).get("schemas", {})
            for unused in ("HTTPValidationError", "ValidationError"):
                schemas.pop(unused, None)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi


class BodyLimit:
    """Refuse request bodies over `limit` bytes with 413, whether declared (Content-Length) or
    streamed (chunked): the body is read here, bounded, and handed on whole."""

    def __init__(self, app, limit: int = MAX_BODY) -> None:
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http" or scope["method"] in ("GET", "HEAD", "DELETE", "OPTIONS"):
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.limit:
            return await self._refuse(send)
        chunks, seen = [], 0
        while True:
            message = await receive()
            if message["type"] == "http.disconnect":
                return None
            chunk = message.get("body", b"")
            seen += len(chunk)
            if seen > self.limit:
                return await self._refuse(send)
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        body = b"".join(chunks)
        sent = False

        async def replay():
            nonlocal sent
            if not sent:
                sent = True
                return {"type": "http.request", "body": body, "more_body": False}
            return await receive()

        return await self.app(scope, replay, send)

    async def _refuse(self, send) -> None:
        data = json.dumps({"error": f"request body over {self.limit} bytes", "where": ""})
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", b"application/json"),
                    (b"content-length", str(len(data)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": data.encode()})
