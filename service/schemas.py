"""Wire types of the API (``JobCreate`` in, ``JobPublic`` / ``JobsPublic`` out, ``ProblemDetail`` for errors).

Ranges are not repeated here: they are read from the solver's own :class:`solver.problem.RunningProblem`
fields (one source of truth, and the OpenAPI schema shows them).  Conversion to and from solver types
lives in :mod:`service.convert` only.
"""
from __future__ import annotations

from typing import Any, Literal, Optional

import annotated_types as at
from pydantic import BaseModel, ConfigDict, Field

from solver.problem import PRESETS, RunningProblem, SolverOptions

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]
PresetName = Literal[tuple(sorted(PRESETS))]  # type: ignore[valid-type]


def _like(name: str, description: str = "", required: bool = False) -> Any:
    """An optional API field with the bounds and description of ``RunningProblem.<name>``."""
    info = RunningProblem.model_fields[name]
    bounds = {}
    for m in info.metadata:
        for k, cls in (("ge", at.Ge), ("gt", at.Gt), ("le", at.Le), ("lt", at.Lt)):
            if isinstance(m, cls):
                bounds[k] = getattr(m, k)
    return Field(... if required else None, description=description or info.description, **bounds)


class SubjectIn(BaseModel):
    """The runner.  Without a preset all three fields are required; with one, each overrides it."""
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    height_m: Optional[float] = _like("height_m", "standing height; the validity box of the gait formulas (adult statures)")
    mass_kg: Optional[float] = _like("mass_kg", "body mass; de Leva's segment fractions are meaningful here (BMI ~13-50)")
    sex: Optional[Literal["male", "female"]] = Field(None, description="selects de Leva's segment tables")


class JobCreate(BaseModel):
    """A running-prediction request: a ``preset`` (its values may be overridden field by field), or
    ``subject``, ``speed_mps`` and ``model`` (then all three are required)."""
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, json_schema_extra={"examples": [
        {"preset": "paper-normal", "options": {"max_iter": 50, "hessian": "limited-memory"}},
        {"subject": {"height_m": 1.8, "mass_kg": 78, "sex": "male"}, "speed_mps": 3.0, "backpack_kg": 20,
         "model": "lower26"}]})

    preset: Optional[PresetName] = Field(None, description="one of the paper's cases")
    subject: Optional[SubjectIn] = None
    speed_mps: Optional[float] = _like("speed_mps", "running speed; slow jog to sprint (gait formula validity)")
    backpack_kg: Optional[float] = _like("backpack_kg", "rigid backpack mass; load-carriage studies reach ~40 kg")
    model: Optional[Literal["lower26", "full55"]] = Field(None, description="lower26 (legs, pelvis, spine) or "
                                                          "full55 (with neck, head and arms)")
    level: Optional[float] = _like("level")
    step_length_m: Optional[float] = _like("step_length_m")
    flight_time_s: Optional[float] = _like("flight_time_s")
    arm_swing: Optional[bool] = Field(None, description="full55 only: the paper's elbow constraints")
    options: Optional[SolverOptions] = Field(None, description="solver options (bounded; see SolverOptions)")
    reuse_result: bool = Field(True, description="an identical normalized request that already converged "
                               "is answered from its stored result (the job says so in reused_from)")


class Progress(BaseModel):
    iteration: int
    objective: Optional[float] = None
    inf_pr: Optional[float] = Field(None, description="primal infeasibility (Ipopt)")
    inf_du: Optional[float] = Field(None, description="dual infeasibility (Ipopt)")
    elapsed_s: float = Field(description="seconds since the solver started this attempt")


class JobError(BaseModel):
    model_config = ConfigDict(extra="allow")
    reason: Literal["solver", "wall_time", "memory_limit", "worker_lost", "internal"]
    detail: str
    solver_status: Optional[str] = None


class JobLinks(BaseModel):
    self: str
    events: str
    result: str
    cancel: str


class JobPublic(BaseModel):
    id: str
    status: JobStatus
    request: dict = Field(description="the full normalized request (a RunningProblem) that is solved")
    preset: Optional[str] = None
    created_at: str
    updated_at: str
    started_at: Optional[str] = Field(None, description="start of the current (or last) attempt")
    finished_at: Optional[str] = None
    attempts: int = Field(description="claims by a worker that counted (a graceful shutdown hands a job back "
                          "without counting)")
    max_attempts: int
    worker: Optional[str] = Field(None, description="host:pid of the worker process of the current attempt "
                                  "(host:pid/starting while its process starts)")
    progress: Optional[Progress] = None
    solver_status: Optional[str] = Field(None, description="Ipopt's return status")
    error: Optional[JobError] = None
    cancel_requested: bool = False
    cancel_requested_at: Optional[str] = None
    result_available: bool = False
    reused_from: Optional[str] = Field(None, description="the job whose stored result answers this one")
    solve_seconds: Optional[float] = None
    links: JobLinks


class JobsPublic(BaseModel):
    jobs: list[JobPublic]
    next_page_token: Optional[str] = None


class FieldError(BaseModel):
    field: str
    detail: str
    allowed: Optional[dict] = None


class ProblemDetail(BaseModel):
    """RFC 9457 problem details (``application/problem+json``)."""
    model_config = ConfigDict(extra="allow")
    type: str = "about:blank"
    title: str
    status: int
    detail: Optional[str] = None
    instance: Optional[str] = None
    field: Optional[str] = None
    errors: Optional[list[FieldError]] = None
