"""The Dask executor (``runpredict serve --executor dask --scheduler tcp://HOST:8786``): solves run as tasks
on a Dask distributed cluster; the job state stays in the service's database.

The queue is the store's, unchanged (:mod:`service.store`): a replica claims a job (``FOR UPDATE SKIP
LOCKED`` on PostgreSQL, a lease and a fresh ``lease_token``), submits one task for the claim under the key
``runpredict-{job_id}-{token}``, and applies what the task reports to the database, fenced by the token.
Any number of replicas can share one database and one cluster: a job is claimed by one of them at a time,
and every replica reaps expired leases (a dead replica's jobs come back to the queue).

Division of work (the Dask counterpart of :mod:`service.pool`, with the same :class:`service.worker.Attempt`
and, by default, the same solver process per attempt):

* the task (:func:`solve_task`, on a stock ``dask worker`` with runpredict installed) needs no database.
  By default (``RUNPREDICT_DASK_ISOLATION=process``) it starts the attempt in a child process of the Dask
  worker, exactly as the local pool starts one (:class:`service.jobproc.JobProcess`: ``python -m
  service.worker``, its address space capped with ``RLIMIT_AS`` at ``RUNPREDICT_JOB_MEMORY_MB``, reports as
  JSON lines on a pipe, killed with the Dask worker process by ``PR_SET_PDEATHSIG``).  The task forwards
  the child's ``start``, ``progress`` and early settlements (a cancel, a limit) as small messages with
  ``Worker.log_event`` on this replica's topic, and returns its terminal report (with the result JSON) as
  the task's value.  It polls two ``distributed.Event`` objects named after the token every ``TASK_POLL_S``,
  ``runpredict-cancel-{token}`` (a cancel: relayed to the child on its stdin, Ipopt stops at its next
  iteration, ``cancelled``; the child's own watchdog settles it after ``cancel_grace_s`` and exits; the task
  SIGKILLs a child still running ``cancel_grace_s + 0.5 s`` after it saw the cancel) and
  ``runpredict-stop-{token}`` (this attempt no longer owns the job: SIGKILL, settle nothing); it also kills
  the child when Dask has released its key (the replica that wanted it is gone) and at the hard wall
  time, ``max_wall_time_s + wall_time_grace_s`` after it started it (``failed`` / ``wall_time``, ``hard
  kill``).  A child that died on its own is read as the local pool reads a dead worker
  (:meth:`JobProcess.settlement`): out of memory on its stderr -> ``failed`` / ``memory_limit`` naming the
  cap; anything else -> the attempt is lost (requeued; ``worker_lost`` after ``max_attempts``).  The Dask
  worker process survives all of these.  ``RUNPREDICT_DASK_ISOLATION=thread`` runs the attempt in the
  task's own thread instead (no process start per job; no memory cap, and a cancel or the wall time stop
  the solve only at its next check: an Ipopt iteration or a build stage);
* the replica renews the leases of its in-flight claims from its own process every ``heartbeat_s``,
  turns cancel requests it reads from the database (any replica may have taken the ``:cancel``) into the
  cancel event, and backs the limits up: a cancel still pending ``cancel_grace_s + 0.5 s`` after it was
  asked is settled ``cancelled`` here; a task running longer than ``max_wall_time_s + wall_time_grace_s``
  (+ ``BACKSTOP_MARGIN_S`` in process isolation, where the task kills first) is settled ``failed`` /
  ``wall_time`` here.  Either way the task is told to stop (the stop event: in process isolation it
  SIGKILLs its child; in thread isolation its thread frees the worker at its next check).

Faults:

* a Dask worker lost mid-solve: the scheduler reruns the task (same key, same claim) on another worker.
  Each run of the task carries a fresh ``run`` id; a second ``start`` for one claim is a new attempt
  (:meth:`Store.reattempt`: ``attempts`` + 1, a ``running`` state event naming the rerun, ``failed`` /
  ``worker_lost`` after ``max_attempts``).  Messages of any other run are ignored, and the settlement is
  fenced by the token: one terminal write, one result, whatever Dask does;
* Dask gave up on the task (``KilledWorker``: ``distributed.scheduler.allowed-failures`` runs lost
  with their workers): a lost attempt (:meth:`Store.lost`): back to the queue, claimed again under a new
  token and key, or ``failed`` / ``worker_lost`` once ``max_attempts`` is reached (tested with
  ``max_attempts`` above Dask's limit; with both at 3 the store's count ends the job first);
* the scheduler restarted (it forgets every task): the client reconnects (or is made anew) and its
  futures come back cancelled; every claim this replica still holds is resubmitted under the same key;
* the replica dies: its client's tasks are released (they kill their solver process, or in thread
  isolation stop at their next check), its leases expire
  and another replica requeues and reclaims the jobs.

Memory: in process isolation each attempt has its own process and the local pool's cap
(``RUNPREDICT_JOB_MEMORY_MB``, an ``RLIMIT_AS`` on the child, which ``dask worker --memory-limit`` does not
see: that limit watches the worker process, which holds no NLP).  In thread isolation the Dask worker
process is shared by every task it runs, so no per-job cap is applied; ``dask worker --memory-limit`` caps it
(the nanny restarts a worker that exceeds it; that counts as a lost run).
"""
from __future__ import annotations

import json
import logging
import os
import queue
import socket
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from typing import Optional

from .settings import Settings
from .store import Claim, Store

log = logging.getLogger("runpredict.dask")

TICK_S = 0.25                # executor loop period (results, cancels, limits)
CANCEL_KILL_MARGIN_S = 0.5   # as service.pool: a cancel pending cancel_grace_s + this is settled here
TASK_POLL_S = 0.5            # the task's Event polling period (two small scheduler RPCs each)
PROC_TICK_S = 0.05           # the task's loop period while its solver process runs (kills, its exit)
BACKSTOP_MARGIN_S = 2.0      # the replica's wall-time backstop waits this much longer than the task's own kill
KEY_PREFIX = "runpredict-"
RERUN_DETAIL = "dask ran the task again: its previous run was lost (its worker died, or the scheduler restarted)"


# ====================================================================== the task (on a Dask worker)
class _DaskReporter:
    """The reporter of :class:`service.worker.Attempt` inside a Dask task: small messages go out at once
    with ``log_event`` (thread-safe on the worker); the terminal report is kept and returned by the task.
    The first settlement wins (as the token's fence does in the database): a later one is neither kept
    nor sent.  ``solver_process``: the attempt runs in a child process, whose PID its ``start`` names
    after the Dask worker process's."""

    def __init__(self, worker, topic: str, token: str, run: str, solver_process: bool = False):
        self.worker, self.topic, self.token, self.run = worker, topic, token, run
        self.solver_process = solver_process
        self.final: Optional[dict] = None
        self.lock = threading.Lock()

    def _send(self, op: str, **kw) -> None:
        self.worker.log_event(self.topic, {"op": op, "token": self.token, "run": self.run, **kw})

    def _keep(self, final: dict) -> bool:
        with self.lock:
            if self.final is not None:
                return False
            self.final = final
            return True

    def started(self, solver_pid: int) -> None:
        """The solver process is running: ``HOST:PID tcp://ADDRESS solver:CHILD`` (the Dask worker first)."""
        self._send("start", proc=f"{socket.gethostname()}:{os.getpid()} {self.worker.address} solver:{solver_pid}")

    def heartbeat(self, job_id, token, lease_s, worker=None):
        # the first one names the process (in process isolation the task has named it already: started());
        # the replica renews the lease itself
        if worker is not None and not self.solver_process:
            self._send("start", proc=f"{worker} {self.worker.address}")

    def progress(self, job_id, token, progress):
        self._send("progress", progress=progress)
        return True

    def finish(self, job_id, token, **kw):
        if self._keep({"op": "finish", **kw}) and kw.get("result") is None:
            # small: settle at once (a cancel before solve() has returned, a limit)
            self._send("finish", **{k: v for k, v in kw.items() if k != "result"})

    def release(self, job_id, token, reason="shutdown"):
        self._keep({"op": "release", "reason": reason})

    def lost(self, job_id, token, detail="the solver process was lost"):
        self._keep({"op": "lost", "detail": detail})


def solve_task(spec: dict) -> dict:
    """One run of one attempt on a Dask worker (plain data in, plain data out).  Returns ``{"run": id,
    "final": {"op": "finish" | "release" | "lost", ...} | None}``.

    ``spec["isolation"]``: ``"process"`` (the default) solves in a child process (:func:`_run_in_process`),
    ``"thread"`` in this thread (:func:`_run_in_thread`)."""
    from distributed import Event, get_client, get_worker

    from .models import FAILED

    worker = get_worker()
    key = worker.get_current_task()
    run = uuid.uuid4().hex
    token = spec["token"]
    isolation = spec.get("isolation", "process")
    reporter = _DaskReporter(worker, spec["topic"], token, run, solver_process=isolation == "process")
    if worker.state.nthreads != 1:
        # Ipopt in parallel threads of one process is not safe (casadi #2929, #3456); one solve per worker
        # process also keeps the worker's own resources to one job in process isolation
        reporter._send("start", proc=f"{socket.gethostname()}:{os.getpid()} {worker.address}")
        return {"run": run, "final": {"op": "finish", "status": FAILED, "error": {
            "reason": "internal", "detail": f"the Dask worker {worker.address} runs {worker.state.nthreads} "
                                            "threads: start Dask workers with --nthreads 1 (Ipopt is not "
                                            "thread-safe)"}}}
    client = get_client()
    cancel, stop = Event(f"runpredict-cancel-{token}", client=client), Event(f"runpredict-stop-{token}", client=client)

    def check() -> tuple[bool, bool]:
        ts = worker.state.tasks.get(key)
        released = ts is None or ts.state == "cancelled"  # nobody wants the result any more
        return (not released and not stop.is_set(), cancel.is_set())

    if isolation == "thread":
        _run_in_thread(spec, reporter, check)
    else:
        _run_in_process(spec, reporter, check)
    return {"run": run, "final": reporter.final}


def _run_in_thread(spec: dict, reporter: _DaskReporter, check) -> None:
    """The attempt in the task's own thread: its watchdog polls ``check`` and settles a cancel it cannot
    bring about in time, but the solve stops only at its next check (no memory cap, nothing killed)."""
    from .worker import Attempt
    Attempt(spec, reporter=reporter, check=check, hard_exit=False).run()


def _run_in_process(spec: dict, reporter: _DaskReporter, check) -> None:
    """The attempt in a child process of this Dask worker (:class:`service.jobproc.JobProcess`, as the
    local pool runs it): capped with ``RLIMIT_AS`` at ``memory_mb``, its reports forwarded through the
    reporter.  Every ``TASK_POLL_S`` this thread polls ``check``: a cancel is relayed to the child (it stops
    at its next check, or its own watchdog settles ``cancelled`` after ``stop_grace_s`` and exits) and the
    child is SIGKILLed if it is still running ``cancel_kill_after_s`` later; it is SIGKILLed at once when
    the attempt no longer owns the job (the stop event, the key released) and at ``wall_s +
    wall_time_grace_s`` (``failed`` / ``wall_time``).  A child that ended without settling is read as the
    local pool reads it (:meth:`JobProcess.settlement`: out of memory, lost, ...)."""
    from .jobproc import KILL_TEXT, JobProcess, apply_report

    job_id, token, lease_s = spec["job_id"], spec["token"], spec["lease_s"]
    child_spec = {k: spec[k] for k in ("job_id", "token", "attempt", "request_json", "lease_s", "heartbeat_s",
                                       "memory_mb", "progress_interval_s", "stop_grace_s") if k in spec}
    child_spec.update(control="stdin", parent_pid=os.getpid(), die_with_parent=True,
                      nice=int(spec.get("nice", 0)))  # 0: the Dask worker's own niceness (runpredict worker --nice)
    kill_after = float(spec.get("cancel_kill_after_s", float(spec.get("stop_grace_s", 0.75)) + CANCEL_KILL_MARGIN_S))
    proc = JobProcess(child_spec, lambda msg: apply_report(reporter, job_id, token, lease_s, msg),
                      wall_s=float(spec.get("wall_s", 3600.0)), wall_time_grace_s=float(spec.get("wall_time_grace_s", 120.0)),
                      control=True, name="solver process")
    # the events are polled in a thread of their own: a slow or unreachable scheduler must not hold up the
    # kills below (the hard wall time is this thread's own clock)
    asked = {"lost": False, "cancel": False}
    done = threading.Event()

    def poll_events() -> None:
        while not done.wait(TASK_POLL_S):
            try:
                owner, cancelled = check()
            except Exception as e:  # the scheduler is briefly unreachable: keep going (the lease covers it)
                print(f"runpredict dask task {job_id}: check failed: {e!r}", file=sys.stderr)
                continue
            asked["lost"] |= not owner
            asked["cancel"] |= cancelled

    try:
        reporter.started(proc.pid)
        threading.Thread(target=poll_events, name=f"events-{job_id}", daemon=True).start()
        cancel_seen = None
        while proc.poll() is None:
            now = time.monotonic()
            if proc.killed_for is None:
                if asked["lost"]:
                    proc.kill("lost")
                elif asked["cancel"] and cancel_seen is None:
                    cancel_seen = now
                    proc.tell("cancel")
            why = proc.enforce(cancel_seen is not None and now - cancel_seen > kill_after, now)
            if why is not None:
                print(f"runpredict dask task {job_id}: {KILL_TEXT[why]}, killing solver process {proc.pid}",
                      file=sys.stderr)
            time.sleep(PROC_TICK_S)
        proc.wait_exited()  # every report applied (the result may be a few MB on the pipe)
    except BaseException:
        proc.kill("lost")
        raise
    finally:
        done.set()
        proc.close()
    how = proc.settlement()
    if how is not None:
        op, kw = how
        getattr(reporter, op)(job_id, token, **kw)


def count_runpredict_tasks(processing: dict) -> set:
    """Keys of runpredict tasks among ``Client.processing()``'s ``{worker: [keys]}``."""
    return {k for keys in processing.values() for k in keys if str(k).startswith(KEY_PREFIX)}


# ====================================================================== the executor (in the service)
@dataclass
class Flight:
    claim: Claim
    key: str
    wall_s: float
    future: object = None
    run: Optional[str] = None          # the run whose messages count
    started: Optional[float] = None    # monotonic, when the current run started
    pid: Optional[int] = None
    cancel_seen: Optional[float] = None
    cancel_sent: bool = False
    lost: bool = False                 # the lease renewal found the claim gone: the loop tells the task
    submitted: float = field(default_factory=time.monotonic)


class DaskExecutor:
    """Same surface as :class:`service.pool.WorkerPool`: ``start``, ``alive``, ``running_pids``, ``stop``."""

    def __init__(self, settings: Settings, store: Store, db_url: str):
        if not settings.scheduler:
            raise ValueError("executor 'dask' needs a scheduler address (--scheduler / RUNPREDICT_SCHEDULER)")
        self.settings, self.store, self.db_url = settings, store, db_url
        self.name = f"{socket.gethostname()}:{os.getpid()}"
        self.topic = f"runpredict-{self.name}-{uuid.uuid4().hex[:8]}"
        self.flights: dict[str, Flight] = {}      # by token
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.closed = threading.Event()
        self.thread: Optional[threading.Thread] = None
        self.renewer: Optional[threading.Thread] = None
        self.applier: Optional[threading.Thread] = None
        self.inbox: queue.Queue = queue.Queue()
        self.client = None
        self.last_error: Optional[str] = None
        self.cancel_kill_after_s = settings.cancel_grace_s + CANCEL_KILL_MARGIN_S
        # with a solver process the task kills it at the hard wall time itself: the replica's settlement is
        # the backstop (a task that cannot report: its worker hung, the scheduler unreachable)
        self.backstop_margin_s = BACKSTOP_MARGIN_S if settings.dask_isolation == "process" else 0.0
        self.cluster_threads = 0                  # solver threads of the cluster, as last seen (_capacity)

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self.thread = threading.Thread(target=self._loop, name="runpredict-dask", daemon=True)
        self.applier = threading.Thread(target=self._apply_loop, name="runpredict-dask-reports", daemon=True)
        self.renewer = threading.Thread(target=self._renew_loop, name="runpredict-dask-leases", daemon=True)
        self.applier.start()
        self.renewer.start()
        self.thread.start()

    def alive(self) -> bool:
        return (self.thread is not None and self.thread.is_alive() and not self.stopping.is_set()
                and self.client is not None and self.client.status == "running")

    def running_pids(self) -> list[int]:
        with self.lock:
            return [f.pid for f in self.flights.values() if f.pid is not None]

    def capacity(self) -> int:
        """The cluster's solver threads as last seen by the claim loop (``/readyz``, ``/metrics``: under
        Dask the solves run there, not on this replica's cores); 0 before it first reached the scheduler."""
        return self.cluster_threads

    def in_flight(self) -> int:
        with self.lock:
            return len(self.flights)

    def stop(self, grace_s: Optional[float] = None) -> None:
        """No new claims; in-flight solves finish within ``grace_s``, the rest go back to the queue."""
        grace_s = self.settings.shutdown_grace_s if grace_s is None else grace_s
        self.stopping.set()
        if self.thread is not None:
            self.thread.join(timeout=10)
        deadline = time.monotonic() + grace_s
        while self.in_flight() and time.monotonic() < deadline:
            self._step(claim=False)
            time.sleep(TICK_S)
        with self.lock:
            left = list(self.flights.values())
            self.flights.clear()
        for f in left:
            self.store.release(f.claim.job_id, f.claim.token, reason="shutdown")
            self._tell_stop(f)
        self.inbox.put(None)
        self.closed.set()
        if self.client is not None:
            try:
                self.client.close(timeout=5)
            except Exception:  # pragma: no cover - the scheduler is gone already
                pass

    # ------------------------------------------------------------ the loop
    def _connect(self):
        from distributed import Client
        if self.client is not None and self.client.status in ("running", "connecting"):
            return self.client
        if self.client is not None:
            try:
                self.client.close(timeout=2)
            except Exception:
                pass
        self.client = Client(self.settings.scheduler, timeout=10, name=f"runpredict-serve-{self.name}")
        self.client.subscribe_topic(self.topic, self._on_event)
        self.scheduler_id = self.client.scheduler_info()["id"]
        log.info("dask executor: connected to %s (scheduler %s)", self.settings.scheduler, self.scheduler_id)
        return self.client

    def _loop(self) -> None:
        last_poll = 0.0
        while not self.stopping.is_set():
            try:
                self._connect()
                now = time.monotonic()
                claim = now - last_poll >= self.settings.poll_s
                if claim:
                    last_poll = now
                    for job_id, status in self.store.reap_expired():
                        log.warning("job %s: lease expired, now %s", job_id, status)
                self._step(claim=claim)
                self.last_error = None
            except Exception as e:  # the database or the scheduler may be briefly unreachable: keep going
                self.last_error = repr(e)
                log.exception("dask executor tick failed")
            self.stopping.wait(TICK_S)

    def _step(self, claim: bool) -> None:
        with self.lock:
            lost = [f for f in self.flights.values() if f.lost]
        for f in lost:
            self._drop(f, stop=True)
        self._check_scheduler()
        self._collect()
        self._enforce_limits()
        if claim and not self.stopping.is_set() and self.client is not None and self.client.status == "running":
            self._claim()

    def _check_scheduler(self) -> None:
        """A restarted scheduler has forgotten our tasks: subscribe again (the futures come back cancelled
        and :meth:`_collect` resubmits them)."""
        c = self.client
        if c is None or c.status != "running":
            return
        sid = c.scheduler_info().get("id")
        if sid != self.scheduler_id:
            log.warning("dask executor: new scheduler %s (was %s): resubscribing", sid, self.scheduler_id)
            self.scheduler_id = sid
            c.subscribe_topic(self.topic, self._on_event)

    def _capacity(self) -> int:
        """Free solver threads on the cluster: its threads minus runpredict tasks it is processing and our
        own submitted tasks (other replicas' tasks still queued on the scheduler are not seen: a claim
        may then wait there briefly, its lease renewed by us)."""
        c = self.client
        total = sum(c.nthreads().values())
        self.cluster_threads = total
        with self.lock:
            mine = {f.key for f in self.flights.values()}
        busy = count_runpredict_tasks(c.processing()) | mine
        return total - len(busy)

    def _claim(self) -> None:
        free = self._capacity()
        while free > 0 and not self.stopping.is_set():
            claims = self.store.claim(f"{self.name}/dask-submitted", self.settings.lease_s, limit=1)
            if not claims:
                break
            self._submit(claims[0])
            free -= 1

    def _spec(self, c: Claim) -> dict:
        return {"job_id": c.job_id, "token": c.token, "attempt": c.attempt, "request_json": c.request_json,
                "topic": self.topic, "lease_s": self.settings.lease_s, "heartbeat_s": self.settings.heartbeat_period_s,
                "memory_mb": self.settings.job_memory_mb, "progress_interval_s": 0.25,
                "stop_grace_s": self.settings.cancel_grace_s, "isolation": self.settings.dask_isolation,
                "cancel_kill_after_s": self.cancel_kill_after_s, "wall_time_grace_s": self.settings.wall_time_grace_s,
                "wall_s": self._wall_s(c)}

    def _wall_s(self, c: Claim) -> float:
        req = json.loads(c.request_json)
        return float(req.get("options", {}).get("max_wall_time_s", self.settings.job_wall_time_s))

    def _submit(self, c: Claim, flight: Optional[Flight] = None) -> None:
        if flight is None:
            flight = Flight(c, f"{KEY_PREFIX}{c.job_id}-{c.token}", self._wall_s(c))
        try:
            flight.future = self.client.submit(solve_task, self._spec(c), key=flight.key, pure=False, retries=0)
        except Exception:
            self.store.release(c.job_id, c.token, reason="the task could not be submitted to Dask")
            raise
        with self.lock:
            self.flights[c.token] = flight
        log.info("job %s attempt %d: dask task %s", c.job_id, c.attempt, flight.key)

    def _renew_loop(self) -> None:
        """Lease renewals in their own thread, database only: a scheduler that is slow or gone (a client
        call waiting for it to come back) must not let the leases of our claims expire."""
        while not self.closed.wait(self.settings.heartbeat_period_s):
            try:
                self._renew_leases()
            except Exception:  # the database is briefly unreachable: the lease covers it
                log.exception("lease renewal failed")

    def _renew_leases(self) -> None:
        with self.lock:
            live = [f for f in self.flights.values() if not f.lost]
        for f in live:
            owner, _ = self.store.heartbeat(f.claim.job_id, f.claim.token, self.settings.lease_s)
            if not owner:  # settled by someone else, or reaped while we could not renew: not ours any more
                f.lost = True

    def _drop(self, f: Flight, stop: bool) -> None:
        with self.lock:
            if self.flights.get(f.claim.token) is not f:
                return
            del self.flights[f.claim.token]
        if stop:
            self._tell_stop(f)
        elif f.future is not None:
            f.future.release()

    def _tell_stop(self, f: Flight) -> None:
        """Ask the task to stop without settling anything, and let Dask forget it."""
        try:
            from distributed import Event
            Event(f"runpredict-stop-{f.claim.token}", client=self.client).set()
            if f.future is not None:
                self.client.cancel(f.future)
        except Exception:  # the scheduler is gone: so is the task
            log.warning("job %s: could not tell the dask task to stop", f.claim.job_id, exc_info=True)

    # ------------------------------------------------------------ results and limits
    def _collect(self) -> None:
        with self.lock:
            done = [f for f in self.flights.values() if f.future is not None and f.future.done()]
        for f in done:
            c = f.claim
            status = f.future.status
            if status == "finished":
                try:
                    out = f.future.result()
                except Exception:  # the result was lost with its worker before we fetched it: run it again
                    status = "cancelled"
                else:
                    self._drop(f, stop=False)
                    self._settle(f, out.get("final"))
                    continue
            if status == "cancelled":  # the scheduler restarted or our connection to it was lost
                if self.stopping.is_set():
                    continue
                log.warning("job %s: dask lost task %s; resubmitting", c.job_id, f.key)
                self._submit(c, f)
                continue
            exc = f.future.exception()
            self._drop(f, stop=False)
            from distributed.scheduler import KilledWorker
            if isinstance(exc, KilledWorker):
                st = self.store.lost(c.job_id, c.token, detail=f"dask gave up on the task: {type(exc).__name__}")
            else:
                log.error("job %s: dask task raised %r", c.job_id, exc)
                st = self.store.finish(c.job_id, c.token, status="failed", error={
                    "reason": "internal", "detail": f"{type(exc).__name__} in the Dask task"})
            log.warning("job %s: dask task ended with %s, job now %s", c.job_id, type(exc).__name__, st)

    def _settle(self, f: Flight, final: Optional[dict]) -> None:
        c = f.claim
        if final is None:  # the task stopped without a word (its run lost the job): whoever owns it settles
            st = self.store.lost(c.job_id, c.token, detail="the dask task ended without settling the job")
            if st:
                log.warning("job %s: task ended unsettled, job now %s", c.job_id, st)
            return
        final = dict(final)
        op = final.pop("op")
        if op == "finish":
            self.store.finish(c.job_id, c.token, **final)
        elif op == "release":
            self.store.release(c.job_id, c.token, reason=final.get("reason", "shutdown"))
        elif op == "lost":  # the solver process died (not of a limit): as a lost local worker
            st = self.store.lost(c.job_id, c.token, detail=final.get("detail", "the solver process was lost"))
            if st:
                log.warning("job %s: %s, job now %s", c.job_id, final.get("detail"), st)

    def _enforce_limits(self) -> None:
        with self.lock:
            live = list(self.flights.values())
        if not live:
            return
        pending = self.store.cancel_requests((f.claim.job_id, f.claim.token) for f in live)
        now, wall_now = time.monotonic(), time.time()
        for f in live:
            c = f.claim
            if c.job_id in pending:
                if not f.cancel_sent:
                    from distributed import Event
                    Event(f"runpredict-cancel-{c.token}", client=self.client).set()
                    f.cancel_sent = True
                if wall_now - pending[c.job_id] > self.cancel_kill_after_s:
                    log.warning("job %s: cancel not honoured in time, settled here", c.job_id)
                    self.store.finish(c.job_id, c.token, status="cancelled")
                    self._drop(f, stop=True)
            elif f.started is not None and now > f.started + f.wall_s + self.settings.wall_time_grace_s + self.backstop_margin_s:
                log.warning("job %s: wall-time backstop, settled here", c.job_id)
                self.store.finish(c.job_id, c.token, status="failed", error={
                    "reason": "wall_time", "detail": f"hard limit: the attempt ran {now - f.started:.0f} s "
                                                     f"(options.max_wall_time_s + {self.settings.wall_time_grace_s:g} s "
                                                     "grace); the Dask task was told to stop"})
                self._drop(f, stop=True)

    # ------------------------------------------------------------ task messages
    def _on_event(self, event) -> None:
        """``subscribe_topic`` handler, on the client's event loop: hand over, never block."""
        self.inbox.put(event[1])

    def _apply_loop(self) -> None:
        while True:
            msg = self.inbox.get()
            if msg is None:
                return
            try:
                self._apply(msg)
            except Exception:  # a lost message: the lease or the task's value settles the job
                log.exception("could not apply a dask task message %r", {k: msg.get(k) for k in ("op", "token")})

    def _apply(self, msg: dict) -> None:
        with self.lock:
            f = self.flights.get(msg.get("token"))
        if f is None:
            return
        c, op = f.claim, msg["op"]
        if op == "start":
            worker = msg.get("proc", "")  # (the scheduler sets "worker" to the worker's address)
            if f.run is None:
                f.run, f.started = msg["run"], time.monotonic()
                self.store.heartbeat(c.job_id, c.token, self.settings.lease_s, worker=worker[:128])
            elif msg["run"] != f.run:  # Dask reran the task: its earlier run (worker) was lost
                st = self.store.reattempt(c.job_id, c.token, worker=worker[:128], detail=RERUN_DETAIL)
                log.warning("job %s: dask reran the task on %s, job now %s", c.job_id, worker, st)
                if st != "running":
                    self._drop(f, stop=True)
                    return
                f.run, f.started = msg["run"], time.monotonic()
            try:
                f.pid = int(worker.split()[0].rsplit(":", 1)[1])
            except (IndexError, ValueError):
                f.pid = None
            return
        if msg.get("run") != f.run:
            return  # a message of a run that no longer counts
        if op == "progress":
            self.store.progress(c.job_id, c.token, msg["progress"])
        elif op == "finish":
            kw = {k: v for k, v in msg.items() if k not in ("op", "token", "run", "worker")}
            if self.store.finish(c.job_id, c.token, **kw):
                self._drop(f, stop=False)
