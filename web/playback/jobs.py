"""What the playback reads of the job store: a job's state, inputs and result, and the jobs one may
compare with.  Plain data (``JobView``), so that the scene code never touches database rows."""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Optional

TERMINAL = ("succeeded", "failed", "cancelled")


@dataclass(frozen=True)
class JobView:
    id: str
    status: str
    preset: Optional[str]
    request: dict
    solver_status: Optional[str]
    error: Optional[dict]
    solve_seconds: Optional[float]
    has_result: bool
    result_id: Optional[str]
    created_at: float

    @property
    def short(self) -> str:
        return self.id[:8]

    def label(self) -> str:
        r = self.request
        pack = r.get("backpack_kg") or 0
        what = self.preset or r.get("model", "?")
        return (f"{self.short} {what}, {r.get('speed_mps', '?')} m/s"
                + (f", pack {pack:g} kg" if pack else "") + f" [{self.status}]")

    def state_text(self) -> str:
        """One line saying why there is or is not something to play."""
        if self.status == "succeeded":
            return f"converged ({self.solver_status})"
        if self.status == "failed":
            reason = (self.error or {}).get("reason", "?")
            if self.has_result:
                return f"failed: not converged (status {self.solver_status or '?'}); showing the solver's last iterate"
            return f"failed ({reason}: {(self.error or {}).get('detail', '')}) and produced no result"
        if self.status == "cancelled":
            return "cancelled: a cancelled job keeps no result"
        if self.status == "queued":
            return "queued: waiting for a solver worker; this page shows the result when it has finished"
        return "running: the solve is in progress; this page shows the result when it has finished"


def view(row) -> JobView:
    return JobView(id=row.id, status=row.status, preset=row.preset, request=json.loads(row.request_json),
                   solver_status=row.solver_status, error=json.loads(row.error_json) if row.error_json else None,
                   solve_seconds=row.solve_seconds, has_result=row.result_id is not None, result_id=row.result_id,
                   created_at=row.created_at)


class JobSource:
    """The store, seen by one owner (``""`` when the service has no API tokens)."""

    def __init__(self, store):
        self.store = store

    def job(self, job_id: str, owner: Optional[str]) -> Optional[JobView]:
        import uuid
        try:
            job_id = str(uuid.UUID(job_id))
        except (ValueError, TypeError):
            return None
        row = self.store.get(job_id, owner=owner)
        return view(row) if row is not None else None

    def result(self, job: JobView) -> Optional[dict]:
        if not job.result_id:
            return None
        res = self.store.result(job.result_id)
        return json.loads(res.result_json) if res is not None else None

    def with_results(self, owner: Optional[str], limit: int = 50) -> list[JobView]:
        rows, _ = self.store.list(owner=owner, statuses=("succeeded", "failed"), page_size=min(limit, 100))
        return [v for v in map(view, rows) if v.has_result]
