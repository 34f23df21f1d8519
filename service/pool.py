"""The local executor: a supervisor thread and up to ``workers`` solver processes, one per claimed job.

The supervisor (in the service process) claims a job, starts ``python -m service.worker`` for it with
the claim (job id, lease token, normalized request) as JSON on stdin, applies the worker's reports
(heartbeats, progress, the result: JSON lines on a pipe; one reader thread per worker) to the database
under the attempt's token -- the worker itself only reads the database -- and watches it:

* the process ends by itself: it has settled the job (finished, cancelled or handed back);
  if not (it crashed: SIGKILL, segfault, abort) the attempt is ``lost`` at once -- the job goes back
  to the queue, or fails with ``worker_lost`` after ``max_attempts``;
* it outlives ``max_wall_time_s + wall_time_grace_s``: SIGKILL, the job fails with ``wall_time``;
* a cancel is pending for longer than ``cancel_grace_s + CANCEL_KILL_MARGIN_S`` (the worker's own stop
  did not land, e.g. a long C++ call in the NLP build holds the GIL): SIGKILL, the job is ``cancelled`` here;
* on shutdown no new claims are made; running attempts get ``shutdown_grace_s`` to finish, then
  SIGTERM (they stop Ipopt and hand the job back), then SIGKILL and the hand-back is done here.

Leases: the supervisor renews the lease of each of its workers whose process is alive and not stopped
(``/proc/PID/stat``), every ``heartbeat_s``, from its own process -- so a solver thread that holds the
GIL for seconds (CasADi's derivative construction does) cannot starve it, while a worker frozen with
SIGSTOP stops being renewed and loses its job when the lease runs out.  The worker also sends its own
heartbeats through the pipe.

Every settlement is fenced by the lease token, so whichever of worker and supervisor writes first
wins and the other changes nothing.  The supervisor also reaps expired leases of any worker (of
this or of a dead replica) every ``poll_s``.  One process per job keeps memory caps and kills exact.

The process itself (start, reports, stderr, kill, how an ended process settles its attempt) is
:class:`service.jobproc.JobProcess`, which the Dask executor's tasks use for the same limits.
"""
from __future__ import annotations

import json
import logging
import os
import signal
import socket
import threading
import time
from dataclasses import dataclass
from typing import Optional

from .jobproc import KILL_TEXT, JobProcess, apply_report, describe_exit
from .settings import Settings
from .store import Claim, Store

log = logging.getLogger("runpredict.pool")

TICK_S = 0.25             # supervisor loop period (cancel enforcement, exits, renewals)
CANCEL_KILL_MARGIN_S = 0.5  # a cancel pending cancel_grace_s + this is enforced by SIGKILL (1.25 s by default)


def _process_state(pid: int) -> str:
    """Linux process state letter (R, S, D, T stopped, t traced, Z zombie), '' if unknown."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return ""


@dataclass
class Slot:
    claim: Claim
    proc: JobProcess

    def exited(self) -> bool:
        return self.proc.exited()


class WorkerPool:
    def __init__(self, settings: Settings, store: Store, db_url: str):
        self.settings, self.store, self.db_url = settings, store, db_url
        self.name = f"{socket.gethostname()}:{os.getpid()}"
        self.slots: list[Slot] = []
        self.stopping = threading.Event()
        self.thread: Optional[threading.Thread] = None
        self.lock = threading.Lock()
        self.last_error: Optional[str] = None
        self.cancel_kill_after_s = settings.cancel_grace_s + CANCEL_KILL_MARGIN_S

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        self.thread = threading.Thread(target=self._loop, name="runpredict-supervisor", daemon=True)
        self.thread.start()

    def alive(self) -> bool:
        return self.thread is not None and self.thread.is_alive() and not self.stopping.is_set()

    def running_pids(self) -> list[int]:
        with self.lock:
            return [s.proc.pid for s in self.slots]

    def capacity(self) -> int:
        """Solver processes this replica runs at once (``/readyz``, ``/metrics``)."""
        return self.settings.workers

    def stop(self, grace_s: Optional[float] = None) -> None:
        """No new claims; running attempts finish within ``grace_s`` or are handed back to the queue."""
        grace_s = self.settings.shutdown_grace_s if grace_s is None else grace_s
        self.stopping.set()
        if self.thread is not None:
            self.thread.join(timeout=10)
        deadline = time.monotonic() + grace_s
        while self._reap_exited() and time.monotonic() < deadline:
            time.sleep(0.1)
        with self.lock:
            for s in self.slots:
                s.proc.killed_for = s.proc.killed_for or "shutdown"
                s.proc.signal(signal.SIGTERM)
        deadline = time.monotonic() + 5.0
        while self._reap_exited() and time.monotonic() < deadline:
            time.sleep(0.1)
        with self.lock:
            for s in self.slots:
                s.proc.kill("shutdown")
        deadline = time.monotonic() + 5.0
        while self._reap_exited() and time.monotonic() < deadline:
            time.sleep(0.05)

    # ------------------------------------------------------------ the loop
    def _loop(self) -> None:
        last_poll = last_beat = 0.0
        while not self.stopping.is_set():
            try:
                now = time.monotonic()
                if now - last_beat >= self.settings.heartbeat_period_s:
                    self._renew_leases()
                    last_beat = now
                self._enforce_limits()
                self._reap_exited()
                if now - last_poll >= self.settings.poll_s:
                    self._tick()
                    last_poll = now
                self.last_error = None
            except Exception as e:  # the database may be briefly unreachable: keep going
                self.last_error = repr(e)
                log.exception("supervisor tick failed")
            self.stopping.wait(min(TICK_S, self.settings.poll_s))

    def _renew_leases(self) -> None:
        with self.lock:
            live = [s for s in self.slots if s.proc.poll() is None and s.proc.killed_for is None]
        for s in live:
            if _process_state(s.proc.pid) not in ("T", "t", "Z", ""):
                self.store.heartbeat(s.claim.job_id, s.claim.token, self.settings.lease_s)

    def _enforce_limits(self) -> None:
        now = time.monotonic()
        with self.lock:
            live = [s for s in self.slots if s.proc.killed_for is None]
        pending = self.store.cancel_requests((s.claim.job_id, s.claim.token) for s in live) if live else {}
        wall_now = time.time()
        with self.lock:
            for s in live:
                overdue = s.claim.job_id in pending and wall_now - pending[s.claim.job_id] > self.cancel_kill_after_s
                why = s.proc.enforce(overdue, now)
                if why is not None:
                    log.warning("job %s: %s, killing worker %d", s.claim.job_id, KILL_TEXT[why], s.proc.pid)

    def _tick(self) -> None:
        for job_id, status in self.store.reap_expired():
            log.warning("job %s: lease expired, now %s", job_id, status)
        with self.lock:
            free = self.settings.workers - len(self.slots)
        while free > 0 and not self.stopping.is_set():
            claims = self.store.claim(f"{self.name}/starting", self.settings.lease_s, limit=1)
            if not claims:
                break
            self._spawn(claims[0])
            free -= 1

    def _spawn(self, c: Claim) -> None:
        req = json.loads(c.request_json)
        wall = float(req.get("options", {}).get("max_wall_time_s", self.settings.job_wall_time_s))
        spec = {"db_url": self.db_url, "job_id": c.job_id, "token": c.token, "attempt": c.attempt,
                "request_json": c.request_json, "lease_s": self.settings.lease_s,
                "heartbeat_s": self.settings.heartbeat_period_s, "memory_mb": self.settings.job_memory_mb,
                "progress_interval_s": 0.25, "stop_grace_s": self.settings.cancel_grace_s, "nice": self.settings.worker_nice, "parent_pid": os.getpid()}
        lease_s = self.settings.lease_s

        def on_report(msg: dict) -> None:  # from the worker's reader thread, fenced by the attempt's token
            apply_report(self.store, c.job_id, c.token, lease_s, msg)

        try:
            proc = JobProcess(spec, on_report, wall_s=wall, wall_time_grace_s=self.settings.wall_time_grace_s)
        except Exception:
            self.store.release(c.job_id, c.token, reason="worker could not be started")
            raise
        with self.lock:
            self.slots.append(Slot(c, proc))
        log.info("job %s attempt %d: worker %d", c.job_id, c.attempt, proc.pid)

    def _reap_exited(self) -> int:
        """Settle the jobs of exited workers; returns how many workers are still running."""
        with self.lock:
            exited = [s for s in self.slots if s.exited()]
            self.slots = [s for s in self.slots if s not in exited]
            left = len(self.slots)
        for s in exited:
            self._settle(s)
        return left

    def _settle(self, s: Slot) -> None:
        """How the worker ended (:meth:`JobProcess.settlement`) written to the database; a worker that
        settled its job already makes these writes no-ops (fenced by the token)."""
        c, how = s.claim, s.proc.settlement()
        if how is None:
            return
        op, kw = how
        if op == "finish":
            self.store.finish(c.job_id, c.token, **kw)
        elif op == "release":
            self.store.release(c.job_id, c.token, **kw)
        else:
            st = self.store.lost(c.job_id, c.token, **kw)
            if st:
                log.warning("job %s: worker %d %s, job now %s", c.job_id, s.proc.pid,
                            describe_exit(s.proc.proc.returncode), st)
