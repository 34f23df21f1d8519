"""One attempt of one job, in its own process: ``python -m service.worker`` with a JSON spec on stdin
(its first line), started by :class:`service.jobproc.JobProcess` for the local pool or a Dask task.

Only plain data crosses the process boundary (the normalized request JSON); the NLP is built here.

The worker never writes to the database.  Its writes (lease renewals, progress, the result) go as JSON
lines through a pipe to its supervisor (:class:`PipeReporter`), which applies them fenced by the
attempt's lease token; the worker only reads (:meth:`Store.peek`).  A worker frozen at any instant
(SIGSTOP, a paused VM) therefore never holds a database lock -- with SQLite a writer frozen inside its
transaction would stall every other writer.  Any object with the reporter methods (e.g. a
:class:`~service.store.Store` for a remote executor with its own connection) can stand in for the pipe.
Under a Dask task (``spec["control"] == "stdin"``) the worker has no database at all: its parent, the
task, relays cancels as lines on stdin (:class:`ParentControl`), renews nothing itself (the replica
does), and the worker dies with the Dask worker process (``PR_SET_PDEATHSIG``).

Three threads of control:

* the main thread builds and solves (:func:`solver.solve.solve`); its iteration callback writes
  progress (throttled, fenced) and returns True to stop Ipopt when a stop was asked for; before Ipopt
  starts, solve() asks :meth:`Attempt.should_stop` between the stages of the NLP build and during the
  initial guess's fit, and a stop found there is settled at once (``cancelled`` / handed back);
* the watchdog thread, independent of the solver, sends a lease renewal every ``heartbeat_s`` (the
  supervisor also renews it from its own process, see :mod:`service.pool`), polls the
  job for a cancel or a lost lease every 0.25 s, notices when its parent service died, and is the
  backstop when the solver does not reach its next check within ``stop_grace_s`` (the service's
  ``cancel_grace_s``; a long build stage, a slow iteration): it then writes ``cancelled`` (or hands
  the job back) itself and ends the process;
* SIGTERM (graceful shutdown of the service) asks for a stop; the attempt hands the job back.

Limits: the address space is capped with ``RLIMIT_AS`` before anything is built; an allocation that
fails at the cap (``MemoryError``, CasADi's ``std::bad_alloc``, a library that cannot be mapped:
:func:`service.outcome.out_of_memory`) or Ipopt's ``Insufficient_Memory`` ends the job ``failed`` with
reason ``memory_limit``, naming the cap and its value.  The wall-time backstop
(SIGKILL) lives in the parent (:mod:`service.pool`, or the Dask task in :mod:`service.dask_executor`).
"""
from __future__ import annotations

import json
import math
import os
import resource
import signal
import socket
import sys
import threading
import time
from typing import Optional

from .db import make_engine
from .models import CANCELLED, FAILED
from .outcome import classify, memory_error, out_of_memory
from .store import Store

POLL_S = 0.25          # cancel / fence polling period
WORKER_NICE = 10       # default of the service's worker_nice: solvers run below the API's priority
STOP_GRACE_S = 0.75    # after a stop request, the solver has this long to reach its callback


def _allocation(e: BaseException) -> str:
    """What failed to allocate, without the exception's text (CasADi's names source paths)."""
    chain, seen = [], set()
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        chain.append(e)
        e = e.__cause__ or e.__context__
    text = " ".join(str(x).lower() for x in chain)
    if "bad_alloc" in text:
        return "std::bad_alloc in CasADi, building or evaluating the NLP"
    if "failed to map segment" in text:
        return "a shared library could not be mapped"
    return f"{type(chain[0]).__name__} in the solving process"


def _finite(x):
    return float(x) if x is not None and math.isfinite(x) else None


class PipeReporter:
    """The worker's writes as JSON lines on a pipe to the supervisor (``service.pool`` applies them)."""

    def __init__(self, fd: int, job_id: str, token: str):
        self.fd, self.job_id, self.token = fd, job_id, token
        self.lock = threading.Lock()

    def _send(self, op: str, **kw) -> None:
        data = (json.dumps({"op": op, **kw}, separators=(",", ":"), allow_nan=False) + "\n").encode()
        with self.lock:
            try:
                view = memoryview(data)
                while view:
                    n = os.write(self.fd, view)
                    view = view[n:]
            except BrokenPipeError:  # the supervisor is gone
                os._exit(70)

    def heartbeat(self, job_id, token, lease_s, worker=None):
        self._send("heartbeat", worker=worker)

    def progress(self, job_id, token, progress):
        self._send("progress", progress=progress)
        return True

    def finish(self, job_id, token, **kw):
        self._send("finish", **kw)

    def release(self, job_id, token, reason="shutdown"):
        self._send("release", reason=reason)


class Attempt:
    """One attempt of one job: solve, report progress, stop on a cancel or a lost lease, settle.

    ``reporter`` takes the writes (heartbeat, progress, finish, release; default ``store``); ``check()``
    answers ``(still_owner, cancel_requested)`` and is polled by the watchdog (default
    ``store.peek``).  ``hard_exit``: the watchdog's backstop ends the process after settling (a worker
    process of its own); without it (a task inside a long-lived Dask worker, :mod:`service.dask_executor`)
    it settles and lets the solver run on to its next check."""

    def __init__(self, spec: dict, store: Optional[Store] = None, reporter=None, *, check=None,
                 hard_exit: bool = True):
        self.spec, self.store = spec, store
        self.out = reporter or store
        self.job_id, self.token = spec["job_id"], spec["token"]
        self.check = check or (lambda: store.peek(self.job_id, self.token))
        self.hard_exit = hard_exit
        self.backstopped = False
        self.stop = threading.Event()
        self.done = threading.Event()
        self.reason = None
        self.stop_at = None
        self.lock = threading.Lock()
        self.last_progress = 0.0
        self.unsent = None  # the latest progress, while throttling holds it back
        self.settled = False  # the stop was settled from should_stop(), before solve() returned
        self.stop_grace_s = float(spec.get("stop_grace_s", STOP_GRACE_S))

    def request_stop(self, reason: str) -> None:
        with self.lock:
            if self.reason is None:
                self.reason, self.stop_at = reason, time.monotonic()
                self.stop.set()

    # ------------------------------------------------------------ watchdog
    def watchdog(self) -> None:
        s = self.spec
        last_beat = 0.0
        while not self.done.wait(POLL_S):
            if "parent_pid" in s and os.getppid() != s["parent_pid"]:
                os._exit(70)  # the service is gone: its successor takes over after the lease
            try:
                if time.monotonic() - last_beat >= s["heartbeat_s"]:
                    self.out.heartbeat(self.job_id, self.token, s["lease_s"])
                    last_beat = time.monotonic()
                owner, cancel = self.check()
            except Exception as e:  # a database hiccup: keep trying; the lease covers it
                print(f"runpredict worker {os.getpid()}: heartbeat failed: {e!r}", file=sys.stderr)
                continue
            if not owner:
                self.request_stop("lost")
            elif cancel:
                self.request_stop("cancel")
            if (self.stop_at is not None and time.monotonic() - self.stop_at > self.stop_grace_s
                    and not self.done.is_set() and not self.backstopped):
                self._backstop()

    def _backstop(self) -> None:
        """The solver did not stop in time: settle the job from here (and end the process, if it is ours)."""
        self.backstopped = True
        try:
            with self.lock:
                first, self.settled = not self.settled, True
            if not first:
                pass
            elif self.reason == "cancel":
                self.out.finish(self.job_id, self.token, status=CANCELLED)
            elif self.reason == "shutdown":
                self.out.release(self.job_id, self.token)
        finally:
            if self.hard_exit:
                os._exit(0)

    # ------------------------------------------------------------ solver side
    def on_progress(self, p) -> bool:
        now = time.monotonic()
        self.unsent = {"iteration": p.iteration, "objective": _finite(p.objective), "inf_pr": _finite(p.inf_pr),
                       "inf_du": _finite(p.inf_du), "elapsed_s": round(p.elapsed_s, 3)}
        if now - self.last_progress >= self.spec["progress_interval_s"] or self.stop.is_set():
            self.last_progress = now
            self._send_progress()
        return self.stop.is_set()

    def should_stop(self) -> bool:
        """``solve(should_stop=...)``: asked between the NLP build stages and during the initial guess.

        Once it says True, solve() is bound to return ``User_Requested_Stop``; a cancel is therefore
        settled here at once (``cancelled``, no result), a shutdown hands the job back -- before solve()
        returns, which takes another ~1 s of freeing the NLP's expression graphs."""
        if not self.stop.is_set():
            return False
        with self.lock:
            first, self.settled = not self.settled, True
        if first:
            if self.reason == "cancel":
                self.out.finish(self.job_id, self.token, status=CANCELLED, solver_status="User_Requested_Stop")
            elif self.reason == "shutdown":
                self.out.release(self.job_id, self.token)
        return True

    def _send_progress(self) -> None:
        d, self.unsent = self.unsent, None
        if d is None:
            return
        try:
            if not self.out.progress(self.job_id, self.token, d):
                self.request_stop("lost")
        except Exception as e:  # progress is best effort; the watchdog decides about ownership
            print(f"runpredict worker {os.getpid()}: progress write failed: {e!r}", file=sys.stderr)

    def run(self) -> None:
        s = self.spec
        threading.Thread(target=self.watchdog, name="watchdog", daemon=True).start()
        self.out.heartbeat(self.job_id, self.token, s["lease_s"], worker=f"{socket.gethostname()}:{os.getpid()}")
        memory_mb = s.get("memory_mb") or 0
        failure = None
        try:
            from solver.problem import RunningProblem
            from solver.solve import solve
            problem = RunningProblem.model_validate_json(s["request_json"])
            t0 = time.monotonic()
            sol = solve(problem, progress=self.on_progress, should_stop=self.should_stop)
            solve_s = time.monotonic() - t0
            self._send_progress()  # the last iteration, if throttling held it back
            result = sol.to_dict()
        except BaseException as e:  # MemoryError, or CasADi's RuntimeError from a failed allocation
            self.done.set()
            if self.reason == "lost" or self.settled:
                return
            if out_of_memory(e):
                failure = memory_error(memory_mb, what=_allocation(e))
            else:
                failure = {"reason": "internal", "detail": f"{type(e).__name__} in the solver worker"}
                print(f"runpredict worker {os.getpid()}: {e!r}", file=sys.stderr)
        if failure is not None:  # reported here, after the except block: the failed build is freed by now
            self.out.finish(self.job_id, self.token, status=FAILED, error=failure)
            return
        self.done.set()
        if self.reason == "lost" or self.settled:
            return
        if self.reason == "shutdown":
            self.out.release(self.job_id, self.token)
            return
        status, error = classify(result["solver"], cancelled=self.reason == "cancel", memory_limit_mb=memory_mb,
                                 max_wall_time_s=problem.options.max_wall_time_s)
        if status == CANCELLED:  # the client no longer wants it; the watchdog may have settled it already
            result = None
        try:
            self.out.finish(self.job_id, self.token, status=status, solver_status=sol.status,
                            error=error, result=result, request_hash=s.get("request_hash"), solve_seconds=solve_s)
        except MemoryError:  # encoding the result JSON needed more than the cap left
            result = None
            self.out.finish(self.job_id, self.token, status=FAILED, solver_status=sol.status, solve_seconds=solve_s,
                            error=memory_error(memory_mb, sol.status, "encoding the result"))


class ParentControl:
    """``check()`` for a worker without a database (``spec["control"] == "stdin"``, the Dask task's solver
    process): its parent sends control lines on stdin after the spec (``{"op": "cancel"}``); the parent
    closing the pipe means it is gone, and so is this process (the parent's lease decides the job).

    Read without a thread of its own (non-blocking, from the watchdog's polls): a thread started before
    the address-space cap would take its stack from the cap's budget (at 150 MB the watchdog's own thread
    then could not start)."""

    def __init__(self, fd: int, pending: bytes = b""):
        self.fd, self.pending, self.cancel = fd, pending, False
        os.set_blocking(fd, False)
        self._parse()

    def _parse(self) -> None:
        *lines, self.pending = self.pending.split(b"\n")
        for line in lines:
            try:
                op = json.loads(line).get("op") if line.strip() else None
            except ValueError:
                continue
            if op == "cancel":
                self.cancel = True

    def check(self) -> tuple[bool, bool]:
        while True:
            try:
                data = os.read(self.fd, 4096)
            except BlockingIOError:
                break
            if not data:  # the parent closed the pipe: it is gone
                os._exit(70)
            self.pending += data
        self._parse()
        return True, self.cancel


def _read_spec(fd: int = 0) -> tuple[dict, bytes]:
    """The spec: stdin's first line (or all of it, when the parent closes stdin after it); the bytes after
    that line are the start of the control lines."""
    data = b""
    while b"\n" not in data:
        chunk = os.read(fd, 65536)
        if not chunk:
            break
        data += chunk
    line, _, rest = data.partition(b"\n")
    return json.loads(line), rest


def _die_with_parent(parent_pid: int) -> None:
    """SIGKILL this process when the thread that started it ends (Linux ``PR_SET_PDEATHSIG``): a solver
    must not outlive the Dask worker process that runs its task, even while it holds the GIL in a long C++
    call (the watchdog's ``parent_pid`` check needs the GIL)."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL, 0, 0, 0)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # pragma: no cover - not Linux: the watchdog's check remains
        pass
    if os.getppid() != parent_pid:  # the parent died before the line above
        os._exit(70)


def main() -> int:
    spec, rest = _read_spec()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole group: the service decides
    if spec.get("die_with_parent") and "parent_pid" in spec:
        _die_with_parent(int(spec["parent_pid"]))
    control = ParentControl(0, rest) if spec.get("control") == "stdin" else None
    # the API answers first: when the solvers and the HTTP server want the same cores, the scheduler gives
    # the server its slice at once (p99 of GET while both cores solve, bench/RESULTS.md); an otherwise idle
    # core still runs the solver at full speed
    try:
        os.nice(int(spec.get("nice", WORKER_NICE)))
    except OSError:  # pragma: no cover - not permitted here: run at the service's priority
        pass
    if spec.get("memory_mb"):
        # what every solve loads, loaded before the cap: at the cap, glibc aborts the process (exit 127)
        # when it cannot allocate a library's thread-local storage, instead of failing an allocation
        import casadi
        casadi.load_nlpsol("ipopt")
        limit = int(spec["memory_mb"]) * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    reporter = PipeReporter(spec["report_fd"], spec["job_id"], spec["token"]) if "report_fd" in spec else None
    if control is not None:  # no database: the parent relays cancels and renews the lease
        attempt = Attempt(spec, None, reporter, check=control.check)
        engine = None
    else:
        engine = make_engine(spec["db_url"])
        attempt = Attempt(spec, Store(engine), reporter)
    signal.signal(signal.SIGTERM, lambda *_: attempt.request_stop("shutdown"))
    attempt.run()
    if engine is not None:
        engine.dispose()
    return 0


if __name__ == "__main__":
    sys.exit(main())
