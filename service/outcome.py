"""How a finished solve maps to a job state (one pure function, used for every outcome).

=========================================  ===========  =====================================================
solver result                              job status   error
=========================================  ===========  =====================================================
``solver.success`` (Ipopt converged)       succeeded    none
``User_Requested_Stop`` after a cancel     cancelled    none (no result is kept)
any failure, address space at the cap      failed       ``memory_limit``
``Maximum_WallTime_Exceeded``              failed       ``wall_time`` (Ipopt's own clock)
any other non-converged status             failed       ``solver`` (infeasible, iteration limit, ...)
=========================================  ===========  =====================================================

In every row but ``cancelled``, the solver's JSON is stored and served at ``/result`` unchanged (it says
``solver.success = false`` itself).  Solver outcomes are results: they are never retried.  Outcomes
without a result are decided elsewhere: the hard wall-time kill (``wall_time``) in :mod:`service.pool`,
a worker that died ``max_attempts`` times (``worker_lost``) in :mod:`service.store`.
"""
from __future__ import annotations

from typing import Optional

from .models import CANCELLED, FAILED, SUCCEEDED


def classify(solver: dict, *, cancelled: bool = False, memory_hit: bool = False,
             max_wall_time_s: Optional[float] = None) -> tuple[str, Optional[dict]]:
    status = str(solver.get("status"))
    if cancelled and status == "User_Requested_Stop":
        return CANCELLED, None
    if solver.get("success"):
        return SUCCEEDED, None
    if memory_hit:
        return FAILED, {"reason": "memory_limit", "solver_status": status,
                        "detail": f"the worker reached its memory cap ({status}); raise RUNPREDICT_JOB_MEMORY_MB "
                                  "or ask for a smaller problem"}
    if status == "Maximum_WallTime_Exceeded":
        return FAILED, {"reason": "wall_time", "solver_status": status,
                        "detail": f"Ipopt stopped at its wall-time limit (options.max_wall_time_s = "
                                  f"{max_wall_time_s:g} s); the last iterate is in the result"}
    return FAILED, {"reason": "solver", "solver_status": status,
                    "detail": f"the solver did not converge ({status}); the result with its diagnostics is "
                              "stored, marked solver.success = false"}


def memory_error(limit_mb: int, status: str = "") -> dict:
    return {"reason": "memory_limit", "solver_status": status or None,
            "detail": f"the worker ran out of its {limit_mb} MB address-space cap (RUNPREDICT_JOB_MEMORY_MB)"}
