"""SQLAlchemy 2 models: ``jobs`` (the durable queue itself), ``results`` and ``job_events``.

Times are float seconds since the epoch (UTC), compared in Python, so that SQLite and PostgreSQL behave
the same; the API renders them as ISO 8601.  The schema is created by the Alembic migrations in
``migrations/`` (a test checks that models and migrations agree), never by ``create_all``.

Job status (``Job.status``), the only states a job is ever in:

``queued``     accepted and durable, waiting for a worker (also: back from a lost worker or a shutdown).
``running``    claimed by one worker under a lease (``lease_token``, ``lease_expires_at``).
``succeeded``  the solver converged (``solver.success``); the result is stored.
``failed``     see ``error.reason``: ``solver`` (Ipopt ended without convergence: the result with its
               diagnostics is stored and served, marked ``solver.success = false``), ``wall_time``,
               ``memory_limit``, ``worker_lost`` (the worker died ``max_attempts`` times) or ``internal``.
``cancelled``  cancelled by a client while queued, or stopped while running.

``succeeded``, ``failed`` and ``cancelled`` are terminal and never change again.
"""
from __future__ import annotations

from typing import Optional

from sqlalchemy import (Boolean, Double, ForeignKey, Index, Integer, String, Text, UniqueConstraint)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column

QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED = "queued", "running", "succeeded", "failed", "cancelled"
STATUSES = (QUEUED, RUNNING, SUCCEEDED, FAILED, CANCELLED)
TERMINAL = frozenset({SUCCEEDED, FAILED, CANCELLED})


class Base(DeclarativeBase):
    pass


class Result(Base):
    """One solver result JSON (``Solution.to_dict()``), written once by the attempt that produced it."""
    __tablename__ = "results"

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    job_id: Mapped[str] = mapped_column(String(36), unique=True)
    request_hash: Mapped[str] = mapped_column(String(64), index=True)
    success: Mapped[bool] = mapped_column(Boolean)
    solver_status: Mapped[str] = mapped_column(String(64))
    versions_json: Mapped[str] = mapped_column(Text)
    result_json: Mapped[str] = mapped_column(Text)
    created_at: Mapped[float] = mapped_column(Double)


class Job(Base):
    __tablename__ = "jobs"
    __table_args__ = (
        UniqueConstraint("owner", "idempotency_key", name="uq_jobs_owner_idempotency_key"),
        Index("ix_jobs_claim", "status", "not_before", "created_at"),
        Index("ix_jobs_owner_created", "owner", "created_at", "id"),
    )

    id: Mapped[str] = mapped_column(String(36), primary_key=True)
    owner: Mapped[str] = mapped_column(String(64), default="")
    status: Mapped[str] = mapped_column(String(16))
    request_json: Mapped[str] = mapped_column(Text)
    request_hash: Mapped[str] = mapped_column(String(64), index=True)
    preset: Mapped[Optional[str]] = mapped_column(String(32))
    idempotency_key: Mapped[Optional[str]] = mapped_column(String(255))
    created_at: Mapped[float] = mapped_column(Double)
    updated_at: Mapped[float] = mapped_column(Double)
    started_at: Mapped[Optional[float]] = mapped_column(Double)
    finished_at: Mapped[Optional[float]] = mapped_column(Double)
    not_before: Mapped[float] = mapped_column(Double)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer)
    lease_token: Mapped[Optional[str]] = mapped_column(String(36))
    lease_expires_at: Mapped[Optional[float]] = mapped_column(Double)
    worker: Mapped[Optional[str]] = mapped_column(String(128))
    cancel_requested_at: Mapped[Optional[float]] = mapped_column(Double)
    progress_json: Mapped[Optional[str]] = mapped_column(Text)
    solver_status: Mapped[Optional[str]] = mapped_column(String(64))
    error_json: Mapped[Optional[str]] = mapped_column(Text)
    result_id: Mapped[Optional[str]] = mapped_column(String(36), ForeignKey("results.id"))
    reused_from: Mapped[Optional[str]] = mapped_column(String(36))
    solve_seconds: Mapped[Optional[float]] = mapped_column(Double)
    event_seq: Mapped[int] = mapped_column(Integer, default=0)


class JobEvent(Base):
    """Everything a client may stream: state changes and progress, numbered per job (``seq`` = SSE ``id``).

    ``seq`` comes from ``jobs.event_seq``, incremented in the same transaction under the job's row lock,
    so a job's events are gap-free and commit in order on both databases."""
    __tablename__ = "job_events"

    job_id: Mapped[str] = mapped_column(String(36), ForeignKey("jobs.id"), primary_key=True)
    seq: Mapped[int] = mapped_column(Integer, primary_key=True)
    kind: Mapped[str] = mapped_column(String(16))
    data_json: Mapped[str] = mapped_column(Text)
    created_at: Mapped[float] = mapped_column(Double)
