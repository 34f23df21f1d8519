"""Fixtures and helpers for the service tests (imported by name by each test module: a second
``conftest.py`` would shadow the solver tests' ``conftest`` module): databases (SQLite file and a private
PostgreSQL schema), and real ``runpredict serve`` processes with real solver worker processes.

PostgreSQL is the server at 127.0.0.1:5432 (database ``test``; ``.ci/run`` starts it).  Each test gets
its own schema, dropped afterwards, so runs never see each other's jobs.
"""
from __future__ import annotations

import os
import uuid

import pytest
from sqlalchemy import text

from service.db import make_engine
from service.migrate import upgrade

PG_BASE = os.environ.get("RUNPREDICT_TEST_PG", "postgresql+psycopg://postgres@127.0.0.1:5432/test")


def _pg_url(schema: str) -> str:
    return f"{PG_BASE}?options=-csearch_path%3D{schema}"


@pytest.fixture
def sqlite_url(tmp_path):
    return f"sqlite:///{tmp_path / 'jobs.db'}"


@pytest.fixture
def pg_url():
    schema = "rp_test_" + uuid.uuid4().hex[:12]
    admin = make_engine(PG_BASE)
    with admin.begin() as c:
        c.execute(text(f"CREATE SCHEMA {schema}"))
    yield _pg_url(schema)
    with admin.begin() as c:
        c.execute(text(f"DROP SCHEMA {schema} CASCADE"))
    admin.dispose()


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request):
    return request.getfixturevalue("sqlite_url" if request.param == "sqlite" else "pg_url")


@pytest.fixture
def engine(db_url):
    e = make_engine(db_url)
    upgrade(e)
    yield e
    e.dispose()


# ---------------------------------------------------------------- real service processes
import json as _json
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

TERMINAL = {"succeeded", "failed", "cancelled"}
# A real, small solve: the paper's normal preset on the coarsest admitted grid (5 control points per
# phase, 8 support nodes), L-BFGS, a few iterations: seconds, mostly the NLP build.  The tolerances are
# set out of reach (with looser ones the path may converge, depending on the
# options), so it ends at the iteration limit, i.e. the job fails with reason "solver".
COARSE = {"n_ctrl_support": 5, "n_ctrl_flight": 5, "n_support_nodes": 8}   # the coarsest admitted grid


def tiny(max_iter: int = 3, **options) -> dict:
    return {"preset": "paper-normal", "options": {"max_iter": max_iter, "hessian": "limited-memory", **COARSE,
                                                  "tol": 1e-10, "constr_viol_tol": 1e-10, **options}}


def converging(max_iter: int) -> dict:
    """A real solve on a coarse grid that converges: the default (exact-Hessian) options, one stage, 6
    control points per DOF and phase (54 iterations, 13 s on an idle core of 2026-12-20's host; on the
    coarsest grid, 5 points, the same solve took 164 iterations and 24.5 s); ``max_iter`` (never reached)
    makes distinct requests."""
    return {"preset": "paper-normal", "options": {"max_iter": max_iter, **COARSE, "n_ctrl_support": 6,
                                                  "n_ctrl_flight": 6, "flight_continuation": False}}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _children(pid: int) -> list[int]:
    try:
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    except FileNotFoundError:  # pragma: no cover
        return []
    return [int(x) for x in out.split()]


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie does not).  A process reaped between the open and the read of its
    ``/proc`` entry makes the read raise ProcessLookupError (seen in the suite): it is gone too."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


class Service:
    """``runpredict serve`` in its own process, on a free loopback port, with its own settings."""

    def __init__(self, db_url: str, log_dir: Path, **env):
        self.db_url, self.log_dir, self.env = db_url, log_dir, env
        self.port = _free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc = None
        self.n = 0
        self.client = httpx.Client(base_url=self.url, timeout=30)

    def start(self, timeout: float = 60) -> "Service":
        env = dict(os.environ, RUNPREDICT_DATABASE_URL=self.db_url, RUNPREDICT_PORT=str(self.port),
                   RUNPREDICT_WORKERS="1", RUNPREDICT_LEASE_S="5", RUNPREDICT_POLL_S="0.2",
                   RUNPREDICT_SHUTDOWN_GRACE_S="0", RUNPREDICT_PLAYBACK="false")
        env.update({f"RUNPREDICT_{k.upper()}": str(v) for k, v in self.env.items()})
        self.n += 1
        self.log = open(self.log_dir / f"serve-{self.port}-{self.n}.log", "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "runpredict.cli", "serve", "--log-level", "info"],
                                     env=env, stdout=self.log, stderr=subprocess.STDOUT)
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            assert self.proc.poll() is None, self.log_text()
            try:
                if self.client.get("/healthz").status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise AssertionError("service did not start:\n" + self.log_text())

    def log_text(self) -> str:
        self.log.flush()
        return Path(self.log.name).read_text()[-5000:]

    def workers(self) -> list[int]:
        return _children(self.proc.pid) if self.proc else []

    def stop(self, sig=signal.SIGTERM, timeout: float = 60) -> int:
        """Signal the service and wait until it and its worker processes are gone."""
        if self.proc is None:
            return 0
        kids = self.workers()
        self.proc.send_signal(sig)
        try:
            rc = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:  # pragma: no cover - liveness guard
            self.proc.kill()
            rc = self.proc.wait()
        t0 = time.monotonic()
        while any(alive(k) for k in kids) and time.monotonic() - t0 < 10:
            time.sleep(0.05)  # orphaned workers notice within 0.25 s that their service is gone
        for k in kids:
            if alive(k):  # pragma: no cover - never leave a solver running
                os.kill(k, signal.SIGKILL)
        self.proc = None
        self.log.close()
        return rc

    # client helpers
    def submit(self, body: dict, **headers) -> dict:
        r = self.client.post("/v1/jobs", json=body, headers=headers)
        assert r.status_code == 202, r.text
        return r.json()

    def job(self, job_id: str) -> dict:
        return self.client.get(f"/v1/jobs/{job_id}").json()

    def wait(self, job_id: str, pred, timeout: float = 120, what: str = "") -> dict:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            j = self.job(job_id)
            if pred(j):
                return j
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {what or pred}: {j}\n{self.log_text()}")

    def wait_terminal(self, job_id: str, timeout: float = 180) -> dict:
        return self.wait(job_id, lambda j: j["status"] in TERMINAL, timeout, "a terminal state")

    def wait_solving(self, job_id: str, iteration: int = 0, timeout: float = 120) -> dict:
        """Until the worker process of the current attempt has reported Ipopt progress."""
        return self.wait(job_id, lambda j: j["status"] == "running" and j["progress"] is not None
                         and j["progress"]["iteration"] >= iteration and "/" not in (j["worker"] or "/"),
                         timeout, f"iteration {iteration}")

    def events(self, job_id: str, last_event_id=None, timeout: float = 180) -> list[dict]:
        headers = {"Last-Event-ID": str(last_event_id)} if last_event_id is not None else {}
        out, ev = [], {}
        with self.client.stream("GET", f"/v1/jobs/{job_id}/events", headers=headers, timeout=timeout) as r:
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/event-stream")
            for line in r.iter_lines():
                if line.startswith("id: "):
                    ev["id"] = int(line[4:])
                elif line.startswith("event: "):
                    ev["event"] = line[7:]
                elif line.startswith("data: "):
                    ev["data"] = _json.loads(line[6:])
                elif line == "" and "data" in ev:
                    out.append(ev)
                    ev = {}
        return out


def worker_pid(job: dict) -> int:
    return int(job["worker"].split(":")[1])


@pytest.fixture
def service_factory(tmp_path):
    made = []

    def make(db_url=None, **env) -> Service:
        s = Service(db_url or f"sqlite:///{tmp_path / 'service.db'}", tmp_path, **env)
        made.append(s)
        return s

    yield make
    for s in made:
        s.stop(signal.SIGKILL)
        s.client.close()
