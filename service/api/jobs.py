"""``/v1/jobs``: submit, list, get (ETag), events (SSE), cancel, result."""
from __future__ import annotations

import asyncio
import functools
import hashlib
import json
import time
import uuid
from typing import Annotated, Optional

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from ..convert import InputError, job_public, normalized_json, request_hash, solver_versions, to_problem
from ..errors import PROBLEM, Conflict, NotFound
from ..models import TERMINAL
from ..schemas import FieldError, JobCreate, JobPublic, JobsPublic, JobStatus, ProblemDetail
from ..store import IdempotencyConflict, NotCancellable, Store
from .deps import get_owner, get_store

_problem = {"model": ProblemDetail, "content": {PROBLEM: {}}}
router = APIRouter(prefix="/v1", tags=["jobs"], dependencies=[Depends(get_owner)],
                   responses={400: _problem, 401: _problem, 413: _problem, 422: _problem})

SSE_POLL_S = 0.25
SSE_KEEPALIVE_S = 15.0


def _etag(body: bytes) -> str:
    return '"' + hashlib.sha256(body).hexdigest()[:32] + '"'


def _matches(if_none_match: Optional[str], etag: str) -> bool:
    if not if_none_match:
        return False
    tags = [t.strip().removeprefix("W/") for t in if_none_match.split(",")]
    return "*" in tags or etag in tags


def _job_response(row, status_code: int = 200, headers: Optional[dict] = None) -> Response:
    body = job_public(row).model_dump_json().encode()
    h = {"ETag": _etag(body), "Cache-Control": "no-cache"}
    h.update(headers or {})
    return Response(body, status_code=status_code, media_type="application/json", headers=h)


def _valid_id(job_id: str) -> str:
    try:
        return str(uuid.UUID(job_id))
    except ValueError:
        raise NotFound(f"no job {job_id!r}") from None


def _load(store: Store, job_id: str, owner: str):
    row = store.get(_valid_id(job_id), owner=owner)
    if row is None:
        raise NotFound(f"no job {job_id!r}")
    return row


def load_result(store: Store, job_id: str, owner: str):
    """``(job row, result row)``; 404 for an unknown job, 409 while there is no result (not finished, or
    finished without one).  Shared by ``/result``, the exports and the offline playback."""
    row = _load(store, job_id, owner)
    if row.result_id is None:
        if row.status in TERMINAL:
            raise Conflict(f"the job is {row.status} and produced no result", kind="no-result", job_status=row.status)
        raise Conflict(f"the job is {row.status}; the result exists once it has finished", kind="not-finished",
                       job_status=row.status)
    return row, store.result(row.result_id)


def result_headers(row, res) -> dict:
    return {"RunPredict-Job-Status": row.status, "RunPredict-Solver-Success": "true" if res.success else "false",
            "RunPredict-Solver-Status": res.solver_status}


@router.post("/jobs", status_code=202, response_model=JobPublic, responses={202: {"headers": {"Location": {}}}},
             summary="Submit a running problem")
def submit(request: Request, body: JobCreate, store: Store = Depends(get_store), owner: str = Depends(get_owner),
           idempotency_key: Annotated[Optional[str], Header(max_length=255)] = None):
    """202 with the job; it is durable before this returns.  ``Idempotency-Key``: the same key with the
    same (normalized) request returns the same job; with another request, 422."""
    settings = request.app.state.settings
    problem = to_problem(body, max_wall_time_s=settings.job_wall_time_s)
    normalized = normalized_json(problem)
    try:
        row, created = store.submit(request_json=normalized, request_hash=request_hash(normalized, solver_versions()),
                                    owner=owner, preset=body.preset, idempotency_key=idempotency_key,
                                    max_attempts=settings.max_attempts,
                                    reuse=settings.reuse_results and body.reuse_result)
    except IdempotencyConflict:
        raise InputError([FieldError(field="Idempotency-Key", detail="this key was already used with a "
                                     "different request")]) from None
    headers = {"Location": f"/v1/jobs/{row.id}"}
    if not created:
        headers["Idempotent-Replayed"] = "true"
    return _job_response(row, 202, headers)


@router.get("/jobs", response_model=JobsPublic, summary="List jobs, newest first")
def list_jobs(store: Store = Depends(get_store), owner: str = Depends(get_owner),
              status: Annotated[Optional[list[JobStatus]], Query()] = None,
              page_size: Annotated[int, Query(ge=1, le=100)] = 20,
              page_token: Annotated[Optional[str], Query(max_length=512)] = None):
    try:
        rows, nxt = store.list(owner=owner, statuses=status or (), page_size=page_size, page_token=page_token)
    except ValueError as e:
        raise InputError([FieldError(field="page_token", detail=str(e))]) from None
    return JobsPublic(jobs=[job_public(r) for r in rows], next_page_token=nxt)


@functools.lru_cache(maxsize=1024)
def _rendered(row) -> tuple[bytes, str]:
    """The body and ETag of a job row.  Keyed by the whole row (every column), so a job that changed in
    any way is rendered anew; a poller of an unchanged job gets the bytes of the previous render."""
    body = job_public(row).model_dump_json().encode()
    return body, _etag(body)


# The hottest route (clients poll it) lives on its own router without FastAPI dependencies: resolving
# them (the router's ``get_owner``, ``get_store``, a header parameter) was a third of the server's CPU per
# GET (cProfile under wrk).  It calls the same ``get_owner`` itself; the header is documented by hand.
lean_router = APIRouter(prefix="/v1", tags=["jobs"], responses={400: _problem, 401: _problem, 413: _problem,
                                                                 422: _problem})


@lean_router.get("/jobs/{job_id}", response_model=JobPublic, summary="One job",
                 responses={304: {"description": "not modified"}, 404: _problem},
                 openapi_extra={"parameters": [{"name": "If-None-Match", "in": "header", "required": False,
                                                "schema": {"type": "string"}}]})
async def get_job(job_id: str, request: Request):
    """One lean read (:meth:`Store.get_fast`), on the event loop for SQLite (a ~20 us local read in WAL
    mode, cheaper than the hop to the thread pool) and in the thread pool for a networked database; the
    rendered body is cached by row content."""
    owner = await get_owner(request)
    store: Store = request.app.state.store
    if_none_match = request.headers.get("if-none-match")
    jid = _valid_id(job_id)
    if store.local:
        row = store.get_fast(jid, owner)
    else:
        row = await run_in_threadpool(store.get_fast, jid, owner)
    if row is None:
        raise NotFound(f"no job {job_id!r}")
    body, etag = _rendered(row)
    if _matches(if_none_match, etag):
        return Response(status_code=304, headers={"ETag": etag})
    return Response(body, media_type="application/json", headers={"ETag": etag, "Cache-Control": "no-cache"})


@router.post("/jobs/{job_id}:cancel", response_model=JobPublic, responses={404: _problem, 409: _problem},
             summary="Cancel a job (queued: at once; running: within 2 s)")
def cancel(job_id: str, store: Store = Depends(get_store), owner: str = Depends(get_owner)):
    try:
        row = store.cancel(_valid_id(job_id), owner=owner)
    except NotCancellable as e:
        raise Conflict(f"the job already {e.args[0]}", kind="job-finished") from None
    if row is None:
        raise NotFound(f"no job {job_id!r}")
    return _job_response(row, 202 if row.status == "running" else 200)


@router.get("/jobs/{job_id}/result", responses={200: {"description": "the solver's result JSON (the schema "
                                                      "`runpredict solve --out` writes)"}, 404: _problem, 409: _problem},
            summary="The solver's result")
def result(job_id: str, store: Store = Depends(get_store), owner: str = Depends(get_owner),
           if_none_match: Annotated[Optional[str], Header()] = None):
    """Exactly the JSON ``runpredict solve`` writes.  A solve that did not converge returns its
    diagnostics: ``solver.success`` is false and the headers say ``RunPredict-Job-Status: failed``.
    409 while the job is not finished (or when it ended without a result)."""
    row, res = load_result(store, job_id, owner)
    etag = '"' + res.id + '"'
    headers = {"ETag": etag, **result_headers(row, res)}
    if _matches(if_none_match, etag):
        return Response(status_code=304, headers=headers)
    return Response(res.result_json, media_type="application/json", headers=headers)


@router.get("/jobs/{job_id}/events", responses={200: {"content": {"text/event-stream": {}}}, 404: _problem},
            summary="Server-Sent Events: progress and state changes until the job ends")
async def events(request: Request, job_id: str, store: Store = Depends(get_store), owner: str = Depends(get_owner),
                 last_event_id: Annotated[Optional[str], Header()] = None):
    """``event: state`` (data: status and details) and ``event: progress`` (data: iteration, objective,
    inf_pr, inf_du, elapsed_s); ``id:`` numbers events per job.  Reconnect with ``Last-Event-ID`` to
    resume after the last event seen.  The stream ends after the terminal state event."""
    row = await run_in_threadpool(_load, store, job_id, owner)
    try:
        after = max(0, int(last_event_id)) if last_event_id else 0
    except ValueError:
        raise InputError([FieldError(field="Last-Event-ID", detail="must be an event id (an integer)")]) from None

    async def stream():
        nonlocal after
        yield "retry: 1000\n\n"
        quiet_since = time.monotonic()
        while True:
            evs = await run_in_threadpool(store.events, row.id, after)
            for e in evs:
                yield f"id: {e.seq}\nevent: {e.kind}\ndata: {e.data_json}\n\n"
                after = e.seq
                if e.kind == "state" and json.loads(e.data_json).get("status") in TERMINAL:
                    return
            if evs:
                quiet_since = time.monotonic()
                continue
            cur = await run_in_threadpool(store.get, row.id)
            if cur.status in TERMINAL and cur.event_seq <= after:
                return
            if request.app.state.shutting_down or await request.is_disconnected():
                return
            if time.monotonic() - quiet_since > SSE_KEEPALIVE_S:
                yield ": keep-alive\n\n"
                quiet_since = time.monotonic()
            await asyncio.sleep(SSE_POLL_S)

    return StreamingResponse(stream(), media_type="text/event-stream",
                             headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})
