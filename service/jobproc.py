"""One solver process per attempt: ``python -m service.worker``, its reports, its kill, how it ended.

Shared by both executors, so that they have the same limits:

* :mod:`service.pool` (the local executor) starts one per claimed job and applies its reports to the
  database;
* :func:`service.dask_executor.solve_task` (a task on a Dask worker) starts one per run of a task, as a
  child of the Dask worker process, and forwards its reports to the replica.

:class:`JobProcess` starts the worker with its spec (JSON) on stdin and a pipe for its reports (JSON lines,
:class:`service.worker.PipeReporter`), calls ``on_report(msg)`` for each report from a reader thread,
copies the worker's stderr to this process's stderr (keeping the last lines: they tell how it died), and
kills it (SIGKILL, naming why: ``cancel``, ``wall_time``, ``shutdown``, ``lost``).  The worker caps its own
address space (``RLIMIT_AS``, ``spec["memory_mb"]``) before it builds anything.

With ``control=True`` stdin stays open after the spec: :meth:`JobProcess.tell` sends the worker a line
(``{"op": "cancel"}``), which is how a worker without a database (the Dask case) learns of a cancel; the
worker ends itself when that pipe closes.

:meth:`JobProcess.settlement` is the one reading of an ended process that had not settled its job (and a
no-op write, fenced by the token, if it had): killed for a cancel -> ``cancelled``; for the wall time ->
``failed`` / ``wall_time``; at shutdown -> handed back; died with an out-of-memory message on stderr ->
``failed`` / ``memory_limit`` naming the cap; killed because the attempt lost the job -> nothing; any other
death -> the attempt is lost (requeued, ``worker_lost`` after ``max_attempts``).
"""
from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections import deque
from typing import Callable, Optional

from .outcome import memory_error, out_of_memory_text

log = logging.getLogger("runpredict.jobproc")


def describe_exit(rc: int) -> str:
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exited with code {rc}"


def worker_env() -> dict:
    env = dict(os.environ)
    # the worker must import the same code as its parent, wherever that was started from
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    # one process per core already: a multi-threaded OpenBLAS in each of them oversubscribes the cores
    # (measured on 2 busy cores: the initial guess's least-squares fit took 11.5 s instead of 1.2 s)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def apply_report(target, job_id: str, token: str, lease_s: float, msg: dict) -> None:
    """One report of a worker (``PipeReporter``'s ops) applied to ``target``: a :class:`~service.store.Store`
    or anything with the same four methods (the Dask task's reporter)."""
    msg = dict(msg)
    op = msg.pop("op")
    if op == "heartbeat":
        target.heartbeat(job_id, token, lease_s, worker=msg.get("worker"))
    elif op == "progress":
        target.progress(job_id, token, msg["progress"])
    elif op == "finish":
        target.finish(job_id, token, **msg)
    elif op == "release":
        target.release(job_id, token, reason=msg.get("reason", "shutdown"))


# what :meth:`JobProcess.enforce` killed for, as the executors log it
KILL_TEXT = {"cancel": "cancel not honoured in time", "wall_time": "wall-time backstop"}


class JobProcess:
    """A started solver worker process.  ``spec`` as :func:`service.worker.main` reads it (without
    ``report_fd``, added here); ``wall_s + wall_time_grace_s`` after the start is :attr:`deadline`."""

    def __init__(self, spec: dict, on_report: Callable[[dict], None], *, wall_s: float, wall_time_grace_s: float,
                 control: bool = False, name: str = "worker"):
        self.spec, self.on_report, self.control, self.name = spec, on_report, control, name
        self.memory_mb = int(spec.get("memory_mb") or 0)
        self.wall_time_grace_s = wall_time_grace_s
        self.started = time.monotonic()
        self.deadline = self.started + wall_s + wall_time_grace_s
        self.killed_for: Optional[str] = None
        self.stderr_tail: deque = deque(maxlen=20)
        self.stdin_lock = threading.Lock()
        r_fd, w_fd = os.pipe()
        try:
            self.proc = subprocess.Popen([sys.executable, "-m", "service.worker"], stdin=subprocess.PIPE,
                                         stderr=subprocess.PIPE, cwd=os.getcwd(), env=worker_env(), pass_fds=(w_fd,))
        except BaseException:
            os.close(r_fd)
            os.close(w_fd)
            raise
        self.pid = self.proc.pid
        os.close(w_fd)
        try:
            self.proc.stdin.write(json.dumps({**spec, "report_fd": w_fd}).encode() + b"\n")
            self.proc.stdin.flush()
            if not control:
                self.proc.stdin.close()
        except BaseException:
            os.close(r_fd)
            self.kill("lost")
            raise
        self.reader = threading.Thread(target=self._read_reports, args=(r_fd,), daemon=True, name=f"reports-{self.pid}")
        self.reader.start()
        self.err_reader = threading.Thread(target=_forward_stderr, args=(self.proc.stderr, self.stderr_tail),
                                           daemon=True, name=f"stderr-{self.pid}")
        self.err_reader.start()

    # ------------------------------------------------------------ state
    def poll(self) -> Optional[int]:
        return self.proc.poll()

    def exited(self) -> bool:
        """The process has ended, every report it sent has been handled and its stderr read to the end."""
        return self.proc.poll() is not None and not self.reader.is_alive() and not self.err_reader.is_alive()

    def wait_exited(self) -> None:
        """Until :meth:`exited` (the readers end when the process's ends of the pipes close)."""
        self.proc.wait()
        self.reader.join()
        self.err_reader.join()

    # ------------------------------------------------------------ control
    def signal(self, sig: int) -> None:
        try:
            self.proc.send_signal(sig)
        except ProcessLookupError:
            pass

    def kill(self, reason: str) -> None:
        """SIGKILL; the first reason given is the one :meth:`settlement` reads."""
        if self.killed_for is None:
            self.killed_for = reason
        self.signal(signal.SIGKILL)

    def enforce(self, cancel_overdue: bool, now: float) -> Optional[str]:
        """The limits both executors hold a solver process to: a cancel not honoured in time, else the
        hard wall time (``now`` on the monotonic clock against :attr:`deadline`).  SIGKILLs for the first
        that applies and returns its reason (``"cancel"`` or ``"wall_time"``); None if neither does or the
        process was already killed."""
        if self.killed_for is not None:
            return None
        reason = "cancel" if cancel_overdue else "wall_time" if now > self.deadline else None
        if reason is not None:
            self.kill(reason)
        return reason

    def tell(self, op: str) -> None:
        """A control line to a worker started with ``control=True`` (best effort: it may be gone)."""
        if not self.control:
            raise RuntimeError("tell() needs a worker started with control=True")
        with self.stdin_lock:
            try:
                self.proc.stdin.write(json.dumps({"op": op}).encode() + b"\n")
                self.proc.stdin.flush()
            except (BrokenPipeError, ValueError, OSError):
                pass

    def close(self) -> None:
        """After the process has ended: close the control pipe."""
        if self.control:
            with self.stdin_lock:
                try:
                    self.proc.stdin.close()
                except (BrokenPipeError, OSError):
                    pass

    # ------------------------------------------------------------ how it ended
    def settlement(self) -> Optional[tuple[str, dict]]:
        """``(op, kwargs)`` for the attempt of an ended process: ``op`` one of ``finish``, ``release``,
        ``lost`` (the Store's and the Dask reporter's methods); ``None``: nothing to write."""
        rc = self.proc.returncode
        if self.killed_for == "cancel":
            return "finish", {"status": "cancelled"}
        if self.killed_for == "wall_time":
            wall = self.deadline - self.started
            return "finish", {"status": "failed", "error": {
                "reason": "wall_time", "detail": f"hard kill: the attempt ran {wall:.0f} s (options.max_wall_time_s "
                                                 f"+ {self.wall_time_grace_s:g} s grace)"}}
        if self.killed_for == "shutdown":
            return "release", {"reason": "shutdown"}
        if self.killed_for == "lost":
            return None
        if rc != 0 and out_of_memory_text("".join(self.stderr_tail)):
            # died of an allocation it could not catch (e.g. glibc aborts when a library's thread-local
            # storage cannot be allocated at the cap): a limit, not a lost worker -- not retried
            log.warning("job %s: %s %d %s out of memory", self.spec.get("job_id"), self.name, self.pid, describe_exit(rc))
            return "finish", {"status": "failed", "error": memory_error(
                self.memory_mb, what=f"the worker process {describe_exit(rc)} at an allocation")}
        # a worker that settled its job already makes this a no-op (fenced by the token)
        return "lost", {"detail": f"worker process {self.pid} {describe_exit(rc)}"}

    # ------------------------------------------------------------ readers
    def _read_reports(self, fd: int) -> None:
        with os.fdopen(fd, "rb") as f:
            for line in f:
                try:
                    self.on_report(json.loads(line))
                except Exception:  # a lost report: the lease or the exit handling settles the job
                    log.exception("job %s: could not apply a report of %s %d", self.spec.get("job_id"), self.name,
                                  self.pid)


def _forward_stderr(pipe, tail: deque) -> None:
    """Copy a worker's stderr to ours, keeping its last lines (they tell how it died)."""
    with pipe:
        for raw in pipe:
            line = raw.decode(errors="replace")
            tail.append(line)
            try:
                sys.stderr.write(line)
                sys.stderr.flush()
            except (OSError, ValueError):  # our stderr is gone: keep draining the pipe
                pass
