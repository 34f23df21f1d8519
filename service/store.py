"""The durable queue and job store: every state change of a job happens here, in one transaction each.

Fencing: a claim gives the attempt a fresh random ``lease_token``; every write an attempt makes
(heartbeat, progress, finish, release) carries ``WHERE id = :id AND status = 'running' AND lease_token
= :token``.  A worker that lost its lease (it was stopped, partitioned, or presumed dead) therefore
changes nothing: its writes match no row and it is told so (``False``).

Claims are atomic: ``SELECT ... FOR UPDATE SKIP LOCKED`` on PostgreSQL (concurrent claimers skip each
other's rows), ``BEGIN IMMEDIATE`` on SQLite (one writer at a time).  Exactly-once results: the result
row is inserted in the same transaction as the fenced terminal update, under the job's row lock, and
``results.job_id`` is unique.
"""
from __future__ import annotations

import base64
import json
import time
import uuid
from collections import namedtuple
from dataclasses import dataclass
from typing import Iterable, Optional

from sqlalchemy import Engine, Row, and_, bindparam, func, insert, select, update
from sqlalchemy.exc import IntegrityError

from .db import is_sqlite, read_tx, write_tx
from .models import (CANCELLED, FAILED, QUEUED, RUNNING, STATUSES, SUCCEEDED, TERMINAL, Job, JobEvent,
                     Result)

__all__ = ["Store", "Claim", "IdempotencyConflict", "NotCancellable"]


class IdempotencyConflict(Exception):
    """The Idempotency-Key was already used with a different request."""


class NotCancellable(Exception):
    """The job already finished (succeeded or failed)."""


@dataclass(frozen=True)
class Claim:
    job_id: str
    token: str
    attempt: int
    request_json: str


def _dumps(obj) -> str:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


# Rows come back as SQLAlchemy ``Row`` objects (attribute access by column name), not ORM instances:
# the store works on Core connections so that each call is exactly one explicit transaction.
JOB_COLS = tuple(Job.__table__.c)
EVENT_COLS = tuple(JobEvent.__table__.c)
RESULT_COLS = tuple(Result.__table__.c)


# The statement of the hottest read (``GET /v1/jobs/{id}``), built once: constructing a 25-column select
# per call costs more than executing it.
_GET_JOB = select(*JOB_COLS).where(Job.id == bindparam("job_id"))
_GET_OWNED_JOB = _GET_JOB.where(Job.owner == bindparam("owner"))


JobRow = namedtuple("JobRow", [c.name for c in JOB_COLS])  # what :meth:`Store.get_fast` returns


def _fence(job_id: str, token: str):
    return and_(Job.id == job_id, Job.status == RUNNING, Job.lease_token == token)


class Store:
    def __init__(self, engine: Engine, now=time.time):
        self.engine = engine
        self.now = now
        self._sqlite = is_sqlite(engine)
        self.local = self._sqlite  # reads are local file reads (no network round trip)
        self._get_compiled = None

    # ---------------------------------------------------------------- events
    def _change(self, conn, where, values: dict, kind: str, data: dict) -> Optional[int]:
        """Fenced UPDATE of one job that also appends one event; returns the event seq or None."""
        now = self.now()
        row = conn.execute(update(Job).where(where).values(**values, updated_at=now,
                                                           event_seq=Job.event_seq + 1)
                           .returning(Job.id, Job.event_seq)).first()
        if row is None:
            return None
        conn.execute(insert(JobEvent).values(job_id=row.id, seq=row.event_seq, kind=kind,
                                             data_json=_dumps(data), created_at=now))
        return row.event_seq

    @staticmethod
    def _state(status: str, **extra) -> dict:
        return {"status": status, **{k: v for k, v in extra.items() if v is not None}}

    # ---------------------------------------------------------------- API side
    def submit(self, *, request_json: str, request_hash: str, owner: str = "", preset: Optional[str] = None,
               idempotency_key: Optional[str] = None, max_attempts: int = 3, reuse: bool = True
               ) -> tuple[Row, bool]:
        """Enqueue a job (durably, before returning).  Returns ``(job, created)``; ``created`` is False
        when the Idempotency-Key names an existing job with the same normalized request."""
        for _ in range(3):
            try:
                return self._submit(request_json, request_hash, owner, preset, idempotency_key, max_attempts,
                                    reuse)
            except IntegrityError:  # a concurrent request with the same key won the insert: read it back
                continue
        raise RuntimeError("could not submit")  # pragma: no cover

    def _submit(self, request_json, request_hash, owner, preset, key, max_attempts, reuse):
        now = self.now()
        with write_tx(self.engine) as conn:
            if key is not None:
                old = conn.execute(select(*JOB_COLS).where(Job.owner == owner, Job.idempotency_key == key)).first()
                if old is not None:
                    if old.request_hash != request_hash:
                        raise IdempotencyConflict(key)
                    return old, False
            job_id = str(uuid.uuid4())
            values = dict(id=job_id, owner=owner, status=QUEUED, request_json=request_json,
                          request_hash=request_hash, preset=preset, idempotency_key=key, created_at=now,
                          updated_at=now, not_before=now, attempts=0, max_attempts=max_attempts, event_seq=1)
            state = self._state(QUEUED)
            if reuse:
                prev = conn.execute(select(Result.id, Result.job_id, Result.solver_status, Job.solve_seconds)
                                    .join(Job, Job.id == Result.job_id)
                                    .where(Result.request_hash == request_hash, Result.success.is_(True))
                                    .order_by(Result.created_at.desc()).limit(1)).first()
                if prev is not None:
                    values.update(status=SUCCEEDED, result_id=prev.id, reused_from=prev.job_id,
                                  solver_status=prev.solver_status, finished_at=now, solve_seconds=prev.solve_seconds)
                    state = self._state(SUCCEEDED, solver_status=prev.solver_status, reused_from=prev.job_id)
            conn.execute(insert(Job).values(**values))
            conn.execute(insert(JobEvent).values(job_id=job_id, seq=1, kind="state", data_json=_dumps(state),
                                                 created_at=now))
            job = conn.execute(select(*JOB_COLS).where(Job.id == job_id)).one()
            return job, True

    def get(self, job_id: str, owner: Optional[str] = None) -> Optional[Row]:
        with read_tx(self.engine) as conn:
            if owner is None:
                return conn.execute(_GET_JOB, {"job_id": job_id}).first()
            return conn.execute(_GET_OWNED_JOB, {"job_id": job_id, "owner": owner}).first()

    def get_fast(self, job_id: str, owner: str = "") -> Optional[JobRow]:
        """:meth:`get` for the hottest read (``GET /v1/jobs/{id}``): the same statement, compiled once for the
        dialect and run on the pooled DBAPI connection, without SQLAlchemy's per-call execution layer (result
        processing, ``BEGIN`` event; ~90 -> ~25 us on SQLite).  One ``SELECT``: its own snapshot on SQLite
        (autocommit mode, WAL); on PostgreSQL the implicit transaction is rolled back before the connection
        goes back to the pool.  The columns are plain str/float/int, so no type processing is lost."""
        sql, names = self._get_sql()
        params = {"job_id": job_id, "owner": owner}
        conn = self.engine.raw_connection()
        try:
            cur = conn.cursor()
            try:
                cur.execute(sql, [params[n] for n in names] if names is not None else params)
                row = cur.fetchone()
            finally:
                cur.close()
            if not self._sqlite:
                conn.rollback()
        finally:
            conn.close()  # back to the pool
        return None if row is None else JobRow._make(row)

    def _get_sql(self):
        if self._get_compiled is None:
            c = _GET_OWNED_JOB.compile(dialect=self.engine.dialect)
            self._get_compiled = (c.string, tuple(c.positiontup) if c.positional else None)
        return self._get_compiled

    def list(self, *, owner: Optional[str] = None, statuses: Iterable[str] = (), page_size: int = 20,
             page_token: Optional[str] = None) -> tuple[list[Row], Optional[str]]:
        """Newest first; keyset pagination on (created_at, id): stable while jobs are added."""
        q = select(*JOB_COLS)
        if owner is not None:
            q = q.where(Job.owner == owner)
        statuses = list(statuses)
        if statuses:
            q = q.where(Job.status.in_(statuses))
        if page_token:
            c, i = decode_page_token(page_token)
            q = q.where((Job.created_at < c) | ((Job.created_at == c) & (Job.id < i)))
        q = q.order_by(Job.created_at.desc(), Job.id.desc()).limit(page_size + 1)
        with read_tx(self.engine) as conn:
            rows = list(conn.execute(q))
        nxt = encode_page_token(rows[page_size - 1].created_at, rows[page_size - 1].id) if len(rows) > page_size else None
        return rows[:page_size], nxt

    def cancel(self, job_id: str, owner: Optional[str] = None) -> Optional[Row]:
        """Queued: cancelled now.  Running: ``cancel_requested_at`` is set and the worker stops the solve
        (its iteration callback, or its watchdog) and writes ``cancelled``.  Already cancelled: no-op.
        Succeeded/failed: :class:`NotCancellable`.  Unknown (or another owner's) id: None."""
        now = self.now()
        with write_tx(self.engine) as conn:
            q = select(Job.status, Job.cancel_requested_at).where(Job.id == job_id).with_for_update()
            if owner is not None:
                q = q.where(Job.owner == owner)
            row = conn.execute(q).first()
            if row is None:
                return None
            if row.status == QUEUED:
                self._change(conn, and_(Job.id == job_id, Job.status == QUEUED),
                             dict(status=CANCELLED, cancel_requested_at=now, finished_at=now), "state",
                             self._state(CANCELLED))
            elif row.status == RUNNING and row.cancel_requested_at is None:
                self._change(conn, and_(Job.id == job_id, Job.status == RUNNING), dict(cancel_requested_at=now),
                             "state", self._state(RUNNING, cancel_requested=True))
            elif row.status in (SUCCEEDED, FAILED):
                raise NotCancellable(row.status)
        return self.get(job_id)

    def events(self, job_id: str, after_seq: int = 0, limit: int = 500) -> list[Row]:
        with read_tx(self.engine) as conn:
            return list(conn.execute(select(*EVENT_COLS).where(JobEvent.job_id == job_id, JobEvent.seq > after_seq)
                                     .order_by(JobEvent.seq).limit(limit)))

    def result(self, result_id: str) -> Optional[Row]:
        with read_tx(self.engine) as conn:
            return conn.execute(select(*RESULT_COLS).where(Result.id == result_id)).first()

    # ---------------------------------------------------------------- worker side
    def claim(self, worker: str, lease_s: float, limit: int = 1) -> list[Claim]:
        now = self.now()
        out = []
        with write_tx(self.engine) as conn:
            ids = conn.execute(select(Job.id).where(Job.status == QUEUED, Job.not_before <= now)
                               .order_by(Job.created_at, Job.id).limit(limit)
                               .with_for_update(skip_locked=True)).scalars().all()
            for job_id in ids:
                token = str(uuid.uuid4())
                seq = self._change(conn, and_(Job.id == job_id, Job.status == QUEUED),
                                   dict(status=RUNNING, attempts=Job.attempts + 1, lease_token=token,
                                        lease_expires_at=now + lease_s, worker=worker, started_at=now,
                                        progress_json=None), "state", {})
                if seq is None:
                    continue
                row = conn.execute(select(Job.attempts, Job.request_json).where(Job.id == job_id)).one()
                conn.execute(update(JobEvent).where(JobEvent.job_id == job_id, JobEvent.seq == seq)
                             .values(data_json=_dumps(self._state(RUNNING, attempt=row.attempts, worker=worker))))
                out.append(Claim(job_id, token, row.attempts, row.request_json))
        return out

    def heartbeat(self, job_id: str, token: str, lease_s: float, worker: Optional[str] = None) -> tuple[bool, bool]:
        """Renew the lease (and name the worker process).  Returns ``(still_owner, cancel_requested)``."""
        values = dict(lease_expires_at=self.now() + lease_s)
        if worker is not None:
            values["worker"] = worker
        with write_tx(self.engine) as conn:
            row = conn.execute(update(Job).where(_fence(job_id, token)).values(**values)
                               .returning(Job.cancel_requested_at)).first()
        return (row is not None, row is not None and row.cancel_requested_at is not None)

    def peek(self, job_id: str, token: str) -> tuple[bool, bool]:
        """Read-only ``(still_owner, cancel_requested)``: cheap enough to poll several times a second."""
        with read_tx(self.engine) as conn:
            row = conn.execute(select(Job.cancel_requested_at).where(_fence(job_id, token))).first()
        return (row is not None, row is not None and row.cancel_requested_at is not None)

    def cancel_requests(self, claims: Iterable[tuple[str, str]]) -> dict[str, float]:
        """For (job_id, token) attempts still running: when a cancel was requested, by job id."""
        claims = list(claims)
        if not claims:
            return {}
        tokens = dict(claims)
        with read_tx(self.engine) as conn:
            rows = conn.execute(select(Job.id, Job.lease_token, Job.cancel_requested_at).where(
                Job.id.in_(list(tokens)), Job.status == RUNNING, Job.cancel_requested_at.is_not(None))).all()
        return {r.id: r.cancel_requested_at for r in rows if tokens.get(r.id) == r.lease_token}

    def progress(self, job_id: str, token: str, progress: dict) -> bool:
        with write_tx(self.engine) as conn:
            return self._change(conn, _fence(job_id, token), dict(progress_json=_dumps(progress)),
                                "progress", progress) is not None

    def finish(self, job_id: str, token: str, *, status: str, solver_status: Optional[str] = None,
               error: Optional[dict] = None, result: Optional[dict] = None, request_hash: Optional[str] = None,
               solve_seconds: Optional[float] = None) -> bool:
        """Terminal write of an attempt (fenced).  ``result`` (the solver JSON) is stored with it."""
        assert status in TERMINAL
        now = self.now()
        with write_tx(self.engine) as conn:
            row = conn.execute(select(Job.request_hash).where(_fence(job_id, token)).with_for_update()).first()
            if row is None:
                return False
            values = dict(status=status, solver_status=solver_status, finished_at=now, lease_token=None,
                          lease_expires_at=None, solve_seconds=solve_seconds,
                          error_json=_dumps(error) if error else None)
            if result is not None:
                rid = str(uuid.uuid4())
                conn.execute(insert(Result).values(
                    id=rid, job_id=job_id, request_hash=request_hash or row.request_hash,
                    success=bool(result["solver"]["success"]), solver_status=str(result["solver"]["status"]),
                    versions_json=_dumps(result["solver"].get("versions", {})), result_json=_dumps(result),
                    created_at=now))
                values["result_id"] = rid
            seq = self._change(conn, _fence(job_id, token), values, "state",
                               self._state(status, solver_status=solver_status, error=error))
            assert seq is not None  # the row is locked and matched the fence just above
            return True

    def release(self, job_id: str, token: str, reason: str = "shutdown") -> bool:
        """Graceful hand-back (service shutdown): queued again, this attempt not counted."""
        with write_tx(self.engine) as conn:
            row = conn.execute(select(Job.cancel_requested_at).where(_fence(job_id, token)).with_for_update()).first()
            if row is None:
                return False
            if row.cancel_requested_at is not None:
                values, state = dict(status=CANCELLED, finished_at=self.now()), self._state(CANCELLED)
            else:
                values = dict(status=QUEUED, attempts=Job.attempts - 1, not_before=self.now())
                state = self._state(QUEUED, requeued=reason)
            return self._change(conn, _fence(job_id, token), dict(values, lease_token=None, lease_expires_at=None,
                                                                  worker=None), "state", state) is not None

    def lost(self, job_id: str, token: Optional[str] = None, detail: str = "worker lost",
             expired_before: Optional[float] = None) -> Optional[str]:
        """The attempt's worker is gone (process died, or its lease expired).  Back to the queue, or
        ``failed`` (reason ``worker_lost``) after ``max_attempts`` attempts, or ``cancelled`` if a cancel
        was pending.  Fenced by ``token`` or by lease expiry.  Returns the new status or None."""
        now = self.now()
        where = and_(Job.id == job_id, Job.status == RUNNING)
        if token is not None:
            where = and_(where, Job.lease_token == token)
        if expired_before is not None:
            where = and_(where, Job.lease_expires_at < expired_before)
        with write_tx(self.engine) as conn:
            row = conn.execute(select(Job.attempts, Job.max_attempts, Job.cancel_requested_at, Job.lease_token)
                               .where(where).with_for_update()).first()
            if row is None:
                return None
            clear = dict(lease_token=None, lease_expires_at=None)
            if row.cancel_requested_at is not None:
                status, values, state = CANCELLED, dict(finished_at=now), self._state(CANCELLED)
            elif row.attempts >= row.max_attempts:
                err = {"reason": "worker_lost", "detail": f"{detail}; attempt {row.attempts} of {row.max_attempts}",
                       "attempts": row.attempts}
                status, values, state = FAILED, dict(finished_at=now, error_json=_dumps(err)), self._state(FAILED, error=err)
            else:
                status, values = QUEUED, dict(not_before=now, worker=None)
                state = self._state(QUEUED, requeued=detail, attempts=row.attempts)
            self._change(conn, and_(where, Job.lease_token == row.lease_token), dict(values, status=status, **clear),
                         "state", state)
            return status

    def reattempt(self, job_id: str, token: str, worker: Optional[str] = None,
                  detail: str = "the executor reran the attempt") -> Optional[str]:
        """The executor started the claim's solve again under the same token (Dask reran the task after
        its worker was lost): ``attempts`` + 1 and a ``running`` event saying so; ``failed`` (reason
        ``worker_lost``) once ``max_attempts`` runs were lost, or ``cancelled`` if a cancel was pending.
        Fenced by ``token``.  Returns the new status or None."""
        now = self.now()
        with write_tx(self.engine) as conn:
            row = conn.execute(select(Job.attempts, Job.max_attempts, Job.cancel_requested_at)
                               .where(_fence(job_id, token)).with_for_update()).first()
            if row is None:
                return None
            clear = dict(lease_token=None, lease_expires_at=None, finished_at=now)
            if row.cancel_requested_at is not None:
                self._change(conn, _fence(job_id, token), dict(clear, status=CANCELLED), "state",
                             self._state(CANCELLED))
                return CANCELLED
            if row.attempts >= row.max_attempts:
                err = {"reason": "worker_lost", "detail": f"{detail}; attempt {row.attempts} of {row.max_attempts}",
                       "attempts": row.attempts}
                self._change(conn, _fence(job_id, token), dict(clear, status=FAILED, error_json=_dumps(err)),
                             "state", self._state(FAILED, error=err))
                return FAILED
            values = dict(attempts=Job.attempts + 1, started_at=now, progress_json=None)
            if worker is not None:
                values["worker"] = worker
            self._change(conn, _fence(job_id, token), values, "state",
                         self._state(RUNNING, attempt=row.attempts + 1, worker=worker, rerun=detail))
            return RUNNING

    def reap_expired(self) -> list[tuple[str, str]]:
        """Requeue (or fail) every running job whose lease has expired; any replica may call this."""
        now = self.now()
        with read_tx(self.engine) as conn:
            ids = conn.execute(select(Job.id).where(Job.status == RUNNING, Job.lease_expires_at < now)).scalars().all()
        out = []
        for job_id in ids:
            st = self.lost(job_id, detail="lease expired (no heartbeat)", expired_before=now)
            if st:
                out.append((job_id, st))
        return out

    # ---------------------------------------------------------------- metrics
    def counts(self) -> dict[str, int]:
        with read_tx(self.engine) as conn:
            rows = conn.execute(select(Job.status, func.count()).group_by(Job.status)).all()
        out = {s: 0 for s in STATUSES}
        out.update({s: n for s, n in rows})
        return out

    def solve_seconds(self) -> list[float]:
        with read_tx(self.engine) as conn:
            return [x for x in conn.execute(select(Job.solve_seconds).where(Job.solve_seconds.is_not(None),
                                                                            Job.reused_from.is_(None))).scalars()]

    def ping(self) -> None:
        with read_tx(self.engine) as conn:
            conn.execute(select(1))


def encode_page_token(created_at: float, job_id: str) -> str:
    return base64.urlsafe_b64encode(_dumps([repr(created_at), job_id]).encode()).decode().rstrip("=")


def decode_page_token(token: str) -> tuple[float, str]:
    """Raises ValueError for a token this service did not make."""
    try:
        c, i = json.loads(base64.urlsafe_b64decode(token + "=" * (-len(token) % 4)))
        return float(c), str(uuid.UUID(i))
    except Exception as e:
        raise ValueError("page_token is not one this service issued") from e
