"""Every error the API returns is ``application/problem+json`` (RFC 9457): ``type``, ``title``,
``status``, ``detail`` and, for bad input, ``field`` (the first offending field) and ``errors`` (all of
them, each with its allowed range).  Never a traceback or a file path.

Exception tree (what a route raises, and the status it becomes)::

    ApiProblem (status given)          -- a deliberate 4xx/5xx with a problem type
    ├── NotFound            404        -- unknown job id (or another token's job)
    ├── Conflict            409        -- e.g. the result of an unfinished job
    └── Unauthorized        401        -- missing or unknown bearer token
    service.convert.InputError  422    -- the request fails validation (field, allowed range)
    RequestValidationError      422    -- FastAPI's schema validation (same format)
    starlette HTTPException     its status (404 route, 405 method, ...)
    anything else               500    -- logged server-side, a bare problem to the client
"""
from __future__ import annotations

import logging
from typing import Optional

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from .convert import InputError, field_errors
from .schemas import FieldError

PROBLEM = "application/problem+json"
TYPE_BASE = "https://runpredict.invalid/problems/"  # documentation anchors, not fetched
log = logging.getLogger("runpredict.api")


class ApiProblem(Exception):
    status = 400
    kind = "bad-request"
    title = "Bad request"

    def __init__(self, detail: str, *, status: Optional[int] = None, kind: Optional[str] = None,
                 title: Optional[str] = None, headers: Optional[dict] = None, **extra):
        super().__init__(detail)
        self.detail = detail
        self.status = status or self.status
        self.kind = kind or self.kind
        self.title = title or self.title
        self.headers = headers
        self.extra = extra


class NotFound(ApiProblem):
    status, kind, title = 404, "not-found", "Not found"


class Conflict(ApiProblem):
    status, kind, title = 409, "conflict", "Conflict"


class Unauthorized(ApiProblem):
    status, kind, title = 401, "unauthorized", "Unauthorized"


def problem_response(status: int, title: str, detail: Optional[str] = None, kind: str = "about:blank",
                     instance: Optional[str] = None, headers: Optional[dict] = None, **extra) -> JSONResponse:
    body = {"type": kind if kind == "about:blank" else TYPE_BASE + kind, "title": title, "status": status}
    if detail:
        body["detail"] = detail
    if instance:
        body["instance"] = instance
    body.update({k: v for k, v in extra.items() if v is not None})
    return JSONResponse(body, status_code=status, media_type=PROBLEM, headers=headers)


def validation_problem(errors: list[FieldError], instance: str) -> JSONResponse:
    errs = [e.model_dump(exclude_none=True) for e in errors]
    detail = "; ".join(f"{e.field}: {e.detail}" + (f" (allowed: {_fmt_allowed(e.allowed)})" if e.allowed else "")
                       for e in errors)
    return problem_response(422, "Invalid request", detail, "validation-error", instance,
                            field=errs[0]["field"] if errs else None, errors=errs)


def _fmt_allowed(a: dict) -> str:
    sym = {"ge": ">=", "gt": ">", "le": "<=", "lt": "<"}
    return ", ".join(f"{sym.get(k, k)} {v}" for k, v in a.items())


def install(app: FastAPI) -> None:
    @app.exception_handler(ApiProblem)
    async def _api(request: Request, exc: ApiProblem):
        return problem_response(exc.status, exc.title, exc.detail, exc.kind, request.url.path, exc.headers,
                                **exc.extra)

    @app.exception_handler(InputError)
    async def _input(request: Request, exc: InputError):
        return validation_problem(exc.errors, request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        errs = []
        for e in exc.errors():
            e = dict(e)
            loc = list(e.get("loc", ()))
            if loc and loc[0] in ("body", "query", "path", "header"):
                loc = loc[1:]
            e["loc"] = loc
            if e.get("type") == "json_invalid":
                e["msg"] = "the body is not valid JSON"
                e["loc"] = []
            errs.append(e)
        return validation_problem(field_errors(errs), request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        import http
        title = http.HTTPStatus(exc.status_code).phrase
        detail = exc.detail if isinstance(exc.detail, str) and exc.detail != title else None
        return problem_response(exc.status_code, title, detail, instance=request.url.path,
                                headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _internal(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return problem_response(500, "Internal server error", "the error was logged on the server",
                                instance=request.url.path)


class BodySizeLimit:
    """ASGI middleware: 413 problem for bodies over ``limit`` bytes (by Content-Length, or while streaming)."""

    def __init__(self, app, limit: int):
        self.app, self.limit = app, limit

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = dict(scope.get("headers") or [])
        cl = headers.get(b"content-length")
        if cl is not None and cl.isdigit() and int(cl) > self.limit:
            return await self._too_large(scope, send)
        seen = 0
        started = False

        async def limited_receive():
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.limit:
                    raise _TooLarge(413, f"the body exceeds {self.limit} bytes")
            return msg

        async def tracking_send(msg):
            nonlocal started
            if msg["type"] == "http.response.start":
                started = True
            await send(msg)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _TooLarge:
            if not started:
                await self._too_large(scope, send)

    async def _too_large(self, scope, send):
        resp = problem_response(413, "Content too large", f"the body exceeds {self.limit} bytes",
                                "too-large", scope.get("path"))
        await resp({"type": "http"}, None, send)


class _TooLarge(StarletteHTTPException):
    """An HTTPException, so that FastAPI's body parsing lets it through to the problem handler."""
