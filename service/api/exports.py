"""``/v1/jobs/{id}/export/{format}``: a job's result in a format other tools read (thin wrappers around
:func:`web.exports.export`; the formats are documented there and in the README)."""
from __future__ import annotations

import json
from enum import Enum
from typing import Annotated, Literal, Optional

from fastapi import APIRouter, Depends, Query, Response
from starlette.concurrency import run_in_threadpool

from web.exports import FORMATS, ExportError, export

from ..errors import Conflict
from ..store import Store
from .deps import get_owner, get_store
from .jobs import _problem, load_result, result_headers

router = APIRouter(prefix="/v1", tags=["exports"], dependencies=[Depends(get_owner)],
                   responses={400: _problem, 401: _problem, 404: _problem, 409: _problem, 413: _problem,
                              422: _problem})

ExportFormat = Enum("ExportFormat", {name: name for name in FORMATS}, type=str)
_DESCRIPTION = "; ".join(f"`{f.name}` ({f.media_type}): {f.description}" for f in FORMATS.values())


@router.get("/jobs/{job_id}/export/{fmt}", summary="The result exported for other tools",
            description="Formats: " + _DESCRIPTION + ". Like `/result`: 404 for an unknown job, 409 while the job "
                        "has no result; an unconverged result is exported too (the headers say so).",
            responses={200: {"content": {f.media_type: {} for f in FORMATS.values()},
                             "description": "the file (Content-Disposition names it)"}})
async def export_result(job_id: str, fmt: ExportFormat, store: Store = Depends(get_store),
                        owner: str = Depends(get_owner),
                        fps: Annotated[Optional[float], Query(gt=0, le=1000, description="bvh only: frame rate "
                                                              "(default 120)")] = None,
                        unit: Annotated[Optional[Literal["cm", "m"]], Query(description="bvh only: offset unit "
                                                                            "(default cm)")] = None):
    row, res = await run_in_threadpool(load_result, store, job_id, owner)
    f = FORMATS[fmt.value]
    options = {k: v for k, v in (("fps", fps), ("unit", unit)) if v is not None}
    if options and f.name != "bvh":
        from ..convert import InputError
        from ..schemas import FieldError
        raise InputError([FieldError(field=k, detail=f"only the bvh export takes {k}") for k in options])
    try:
        body = await run_in_threadpool(export, json.loads(res.result_json), f.name, **options)
    except ExportError as e:
        raise Conflict(f"the stored result cannot be exported as {f.name}: {e}", kind="not-exportable") from None
    name = f"runpredict-{row.id[:8]}{f.suffix}"
    return Response(body, media_type=f.media_type, headers={
        "Content-Disposition": f'attachment; filename="{name}"', **result_headers(row, res)})
