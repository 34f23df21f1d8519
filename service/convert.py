"""The one place where API types meet solver types: request -> :class:`RunningProblem`, rows -> wire types,
pydantic / gait errors -> field errors with the allowed range."""
from __future__ import annotations

import datetime as dt
import functools
import hashlib
import json
from typing import Iterable, Optional

from pydantic import ValidationError

from solver.gait import GaitError
from solver.problem import RunningProblem

from .schemas import FieldError, JobCreate, JobPublic

SERVICE_VERSION = "0.1.0"
_SUBJECT_FIELDS = ("height_m", "mass_kg", "sex")
_BOUND_KEYS = ("ge", "gt", "le", "lt")


class InputError(Exception):
    """A request the service refuses (422), with one entry per offending field."""

    def __init__(self, errors: list[FieldError]):
        self.errors = errors
        super().__init__("; ".join(f"{e.field}: {e.detail}" for e in errors))


def _api_field(name: str) -> str:
    return f"subject.{name}" if name in _SUBJECT_FIELDS else name


def _model_bounds(model, name: str) -> Optional[dict]:
    import annotated_types as at
    info = model.model_fields.get(name)
    if info is None:
        return None
    out = {}
    for m in info.metadata:
        for k, cls in (("ge", at.Ge), ("gt", at.Gt), ("le", at.Le), ("lt", at.Lt)):
            if isinstance(m, cls):
                out[k] = getattr(m, k)
    return out or None


def allowed_range(path: list[str]) -> Optional[dict]:
    """The full admitted range of a request field (from the solver's models), e.g. ``subject.height_m``."""
    from solver.problem import SolverOptions
    if len(path) == 2 and path[0] == "options":
        return _model_bounds(SolverOptions, path[1])
    if len(path) == 2 and path[0] == "subject":
        return _model_bounds(RunningProblem, path[1])
    if len(path) == 1:
        return _model_bounds(RunningProblem, path[0])
    return None


def field_errors(errors: Iterable[dict], strip: tuple = ()) -> list[FieldError]:
    """pydantic ``errors()`` entries -> :class:`FieldError` (dotted API path, message, allowed range)."""
    out = []
    for err in errors:
        loc = [str(x) for x in err.get("loc", ())]
        if loc[:len(strip)] == list(strip):
            loc = loc[len(strip):]
        ctx = err.get("ctx") or {}
        gait = ctx.get("error")
        if isinstance(gait, GaitError):
            out.append(FieldError(field=_api_field(gait.field), detail=str(gait),
                                  allowed={"ge": gait.allowed[0], "le": gait.allowed[1]}))
            continue
        allowed = {k: ctx[k] for k in _BOUND_KEYS if k in ctx} or None
        if allowed:
            allowed = allowed_range(loc) or allowed
        if err.get("type") == "literal_error" and "expected" in ctx:
            allowed = {"one_of": ctx["expected"]}
        path = ".".join(loc) or "body"
        if loc and loc[0] in _SUBJECT_FIELDS:
            path = _api_field(path)
        detail = "unknown field (not part of the request schema)" if err.get("type") == "extra_forbidden" \
            else err.get("msg", "invalid")
        out.append(FieldError(field=path, detail=detail, allowed=allowed))
    return out


def to_problem(body: JobCreate, max_wall_time_s: Optional[float] = None) -> RunningProblem:
    """Validate a request against the solver's own model (gait formulas included).  Raises InputError."""
    fields = body.model_dump(exclude_none=True, exclude={"preset", "subject", "reuse_result", "options"})
    if body.subject is not None:
        fields.update(body.subject.model_dump(exclude_none=True))
    if body.options is not None:
        fields["options"] = body.options
    if body.preset is None:
        missing = [f for f in ("subject", "speed_mps", "model") if getattr(body, f) is None]
        if body.subject is not None:
            missing += [f"subject.{f}" for f in _SUBJECT_FIELDS if getattr(body.subject, f) is None]
        if missing:
            raise InputError([FieldError(field=f, detail="required unless a preset is given") for f in missing])
    try:
        problem = RunningProblem.preset(body.preset, **fields) if body.preset else RunningProblem(**fields)
    except ValidationError as e:
        raise InputError(field_errors(e.errors())) from None
    except GaitError as e:  # raised outside pydantic's wrapping
        raise InputError([FieldError(field=_api_field(e.field), detail=str(e),
                                     allowed={"ge": e.allowed[0], "le": e.allowed[1]})]) from None
    if max_wall_time_s is not None and problem.options.max_wall_time_s > max_wall_time_s:
        raise InputError([FieldError(field="options.max_wall_time_s",
                                     detail=f"this service allows at most {max_wall_time_s:g} s per job",
                                     allowed={"gt": 0, "le": max_wall_time_s})])
    return problem


def normalized_json(problem: RunningProblem) -> str:
    return json.dumps(problem.model_dump(mode="json"), sort_keys=True, separators=(",", ":"), allow_nan=False)


def solver_versions() -> dict:
    """What decides whether a stored result still answers a request: this service and the solver stack.
    Read once per process (``importlib.metadata`` scans ``sys.path`` on every call: ~ms per submission)."""
    return dict(_solver_versions())


@functools.lru_cache(maxsize=1)
def _solver_versions() -> dict:
    import importlib.metadata as md
    from solver import FORMULATION
    out = {"runpredict": SERVICE_VERSION, "formulation": FORMULATION}
    for pkg in ("casadi", "numpy", "pydantic"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:  # pragma: no cover
            out[pkg] = "?"
    return out


def request_hash(normalized: str, versions: dict) -> str:
    return hashlib.sha256((normalized + json.dumps(versions, sort_keys=True)).encode()).hexdigest()


def iso(t: Optional[float]) -> Optional[str]:
    if t is None:
        return None
    return dt.datetime.fromtimestamp(t, dt.timezone.utc).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def job_public(row, prefix: str = "/v1/jobs") -> JobPublic:
    base = f"{prefix}/{row.id}"
    return JobPublic(
        id=row.id, status=row.status, request=json.loads(row.request_json), preset=row.preset,
        created_at=iso(row.created_at), updated_at=iso(row.updated_at), started_at=iso(row.started_at),
        finished_at=iso(row.finished_at), attempts=row.attempts, max_attempts=row.max_attempts,
        worker=row.worker,
        progress=json.loads(row.progress_json) if row.progress_json else None,
        solver_status=row.solver_status, error=json.loads(row.error_json) if row.error_json else None,
        cancel_requested=row.cancel_requested_at is not None, cancel_requested_at=iso(row.cancel_requested_at),
        result_available=row.result_id is not None,
        reused_from=row.reused_from, solve_seconds=row.solve_seconds,
        links={"self": base, "events": f"{base}/events", "result": f"{base}/result", "cancel": f"{base}:cancel"})
