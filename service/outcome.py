"""How a finished solve maps to a job state (one pure function, used for every outcome).

=========================================  ===========  =====================================================
solver result                              job status   error
=========================================  ===========  =====================================================
``solver.success`` (Ipopt converged)       succeeded    none
``User_Requested_Stop`` after a cancel     cancelled    none (no result is kept)
``Insufficient_Memory`` (Ipopt, MUMPS)      failed       ``memory_limit`` (names the cap and its value)
``Maximum_WallTime_Exceeded``              failed       ``wall_time`` (Ipopt's own clock)
any other non-converged status             failed       ``solver`` (infeasible, iteration limit, ...)
=========================================  ===========  =====================================================

In every row but ``cancelled``, the solver's JSON is stored and served at ``/result`` unchanged (it says
``solver.success = false`` itself).  Solver outcomes are results: they are never retried.  Outcomes
without a result: an allocation that fails in the solving process (:func:`out_of_memory`: ``MemoryError``,
CasADi's ``std::bad_alloc``, a library that cannot be mapped) is ``memory_limit`` (:func:`memory_error`,
decided in :mod:`service.worker`); the others are decided elsewhere: the hard wall-time kill (``wall_time``) in :mod:`service.pool`,
a worker that died ``max_attempts`` times (``worker_lost``) in :mod:`service.store`.
"""
from __future__ import annotations

import errno
from typing import Optional

from .models import CANCELLED, FAILED, SUCCEEDED


def classify(solver: dict, *, cancelled: bool = False, memory_limit_mb: int = 0,
             max_wall_time_s: Optional[float] = None) -> tuple[str, Optional[dict]]:
    status = str(solver.get("status"))
    if cancelled and status == "User_Requested_Stop":
        return CANCELLED, None
    if solver.get("success"):
        return SUCCEEDED, None
    if status == "Insufficient_Memory":
        return FAILED, memory_error(memory_limit_mb, status, "Ipopt could not allocate its linear solver's memory")
    if status == "Maximum_WallTime_Exceeded":
        return FAILED, {"reason": "wall_time", "solver_status": status,
                        "detail": f"Ipopt stopped at its wall-time limit (options.max_wall_time_s = "
                                  f"{max_wall_time_s:g} s); the last iterate is in the result"}
    return FAILED, {"reason": "solver", "solver_status": status,
                    "detail": f"the solver did not converge ({status}); the result with its diagnostics is "
                              "stored, marked solver.success = false"}


_OOM_TEXT = ("bad_alloc", "cannot allocate memory", "out of memory", "failed to map segment")  # lower case


def out_of_memory_text(text: str) -> bool:
    """A worker's last stderr lines tell that it died of a failed allocation it could not catch (glibc's
    ``cannot allocate memory for thread-local data: ABORT`` when a library is loaded at the cap, an uncaught
    ``std::bad_alloc``, OpenBLAS's ``Memory allocation still failed after 10 retries, giving up``, Python's
    ``can't start new thread`` when a thread's stack cannot be mapped under the cap)."""
    text = text.lower()
    return any(t in text for t in _OOM_TEXT + ("memoryerror", "memory allocation still failed",  # OpenBLAS
                                               "can't start new thread"))


def out_of_memory(exc: BaseException) -> bool:
    """An allocation failed: ``MemoryError``, ``ENOMEM``, or a C++ ``std::bad_alloc`` that CasADi turned into
    a ``RuntimeError`` (``Error calling SXFunction::init ...: std::bad_alloc``), anywhere in the chain."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, MemoryError) or (isinstance(exc, OSError) and exc.errno == errno.ENOMEM):
            return True
        if isinstance(exc, (RuntimeError, OSError, ImportError)):
            text = str(exc).lower()
            if any(t in text for t in _OOM_TEXT):
                return True
        exc = exc.__cause__ or exc.__context__
    return False


def memory_error(limit_mb: int, status: str = "", what: str = "") -> dict:
    """``failed`` / ``memory_limit``: names the cap (``RUNPREDICT_JOB_MEMORY_MB``) and its value."""
    what = f" ({what})" if what else ""
    if limit_mb:
        detail = (f"out of memory under the worker's address-space cap RUNPREDICT_JOB_MEMORY_MB = {limit_mb} MB"
                  f"{what}; raise the cap or ask for a smaller problem")
    else:
        detail = f"out of memory (no RUNPREDICT_JOB_MEMORY_MB cap is set: the machine's memory ran out){what}"
    return {"reason": "memory_limit", "solver_status": status or None, "limit_mb": limit_mb or None,
            "detail": detail}
