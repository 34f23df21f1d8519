"""The whole service with real worker processes and the real solver (tiny limits: a few seconds a
solve), on SQLite: submit -> SSE -> result, cancel, limits.  At most 2 solver processes at a time."""
from __future__ import annotations

import datetime as dt
import json
import time

import pytest
from sqlalchemy import func, select

from service.db import make_engine
from service.models import Result
from solver.problem import RunningProblem

from svc_fixtures import Service, service_factory, tiny  # noqa: F401

pytestmark = pytest.mark.slow

SOLVER_KEYS = {"request", "gait", "solver", "model", "trajectory", "stride", "checks", "design"}


def ts(s: str) -> float:
    return dt.datetime.fromisoformat(s.replace("Z", "+00:00")).timestamp()


def results_of(db_url: str, job_id: str) -> int:
    e = make_engine(db_url)
    with e.connect() as c:
        n = c.execute(select(func.count()).select_from(Result).where(Result.job_id == job_id)).scalar_one()
    e.dispose()
    return n


@pytest.fixture(scope="module")
def svc(tmp_path_factory):
    d = tmp_path_factory.mktemp("svc")
    s = Service(f"sqlite:///{d / 'jobs.db'}", d, workers=2).start()
    yield s
    s.stop()
    s.client.close()


def test_submit_stream_and_result(svc):
    job = svc.submit(tiny(3))
    events = svc.events(job["id"])  # follows the live solve to its end
    ids = [e["id"] for e in events]
    assert ids == list(range(1, len(ids) + 1))
    states = [e["data"]["status"] for e in events if e["event"] == "state"]
    assert states[0] == "queued" and states[1] == "running" and states[-1] == "failed"
    progress = [e["data"] for e in events if e["event"] == "progress"]
    assert progress and progress[-1]["iteration"] == 3
    assert set(progress[0]) == {"iteration", "objective", "inf_pr", "inf_du", "elapsed_s"}

    final = svc.job(job["id"])
    assert final["status"] == "failed" and final["attempts"] == 1
    assert final["solver_status"] == "Maximum_Iterations_Exceeded"
    assert final["error"]["reason"] == "solver" and final["error"]["solver_status"] == "Maximum_Iterations_Exceeded"
    assert final["result_available"] and final["progress"]["iteration"] == 3 and final["solve_seconds"] > 0

    r = svc.client.get(f"/v1/jobs/{job['id']}/result")
    assert r.status_code == 200 and r.headers["content-type"] == "application/json"
    assert r.headers["runpredict-solver-success"] == "false" and r.headers["runpredict-job-status"] == "failed"
    res = json.loads(r.content)
    assert set(res) == SOLVER_KEYS  # exactly the schema `runpredict solve --out` writes
    assert res["solver"]["success"] is False and res["solver"]["status"] == "Maximum_Iterations_Exceeded"
    assert res["solver"]["iterations"] == 3
    assert RunningProblem.model_validate(res["request"]) == RunningProblem.model_validate(final["request"])
    assert svc.client.get(f"/v1/jobs/{job['id']}/result", headers={"If-None-Match": r.headers["etag"]}
                          ).status_code == 304

    # resume: after any event id, exactly the rest; after the last one, nothing (the job has ended)
    mid = ids[len(ids) // 2]
    rest = svc.events(job["id"], last_event_id=mid)
    assert [e["id"] for e in rest] == ids[ids.index(mid) + 1:]
    assert rest[-1] == events[-1]
    assert svc.events(job["id"], last_event_id=ids[-1]) == []

    # a non-converged result is not reused: the same request is solved again
    again = svc.submit(tiny(3))
    assert again["status"] == "queued" and again["reused_from"] is None
    svc.client.post(f"/v1/jobs/{again['id']}:cancel")

    m = svc.client.get("/metrics").text
    assert 'runpredict_jobs{status="failed"}' in m and "runpredict_solve_seconds_count" in m
    assert svc.client.get("/readyz").json()["checks"] == {"database": "ok", "workers": "ok"}


def test_cancel_running_within_two_seconds(svc):
    """Two running jobs: one inside Ipopt (its iteration callback stops it), one still building its NLP
    (no callback yet: the worker's watchdog settles it).  Both end ``cancelled`` within 2 s."""
    solving = svc.submit(tiny(2000))
    svc.wait_solving(solving["id"], iteration=1)
    building = svc.submit(tiny(2000))
    svc.wait(building["id"], lambda j: j["status"] == "running" and "/" not in (j["worker"] or "/")
             and j["progress"] is None, what="a worker building the NLP")
    for job in (building, solving):
        r = svc.client.post(f"/v1/jobs/{job['id']}:cancel")
        assert r.status_code == 202 and r.json()["cancel_requested"]
    for job in (building, solving):
        end = svc.wait_terminal(job["id"], timeout=30)
        assert end["status"] == "cancelled", end
        assert ts(end["finished_at"]) - ts(end["cancel_requested_at"]) <= 2.0, end
        assert end["error"] is None
    assert not svc.job(solving["id"])["result_available"]  # a cancelled job keeps no result
    assert svc.client.get(f"/v1/jobs/{solving['id']}/result").status_code == 409
    assert svc.client.post(f"/v1/jobs/{solving['id']}:cancel").status_code == 200  # already cancelled: no-op


def test_cancel_during_the_nlp_build_is_honoured_by_the_solver(service_factory):
    """With the worker's backstops out of the way (``cancel_grace_s`` = 60 s), a cancel that arrives while
    the worker is building the NLP is honoured by the solver's own check (``solve(should_stop=...)``,
    asked between the pieces of every build stage, ``solver.stopping``): the job ends ``cancelled`` with
    ``User_Requested_Stop``, before Ipopt ever started, and no process was killed.  The 6 s bound is
    the longest piece between two checks plus polling, with room: one node group's Hessian, ~1.3 s on
    2026-12-20's host (~2x slower than 2026-12-12's); a worker's backstop would act only after 60 s.
    Before the checks went between the node groups, the whole derivative construction (4.6 s there)
    was one piece, and this test once took 6.8 s in CI.  The full-body model: its build (~7 s on an
    idle core of that host) is long enough to land in (lower26's is ~2 s)."""
    s = service_factory(cancel_grace_s=60).start()
    # into the imports / the transcription, the derivatives, nlpsol or the guess
    for delay in (0.0, 1.0, 2.0):
        job = s.submit({**tiny(2000), "preset": "paper-fullbody"})
        s.wait(job["id"], lambda j: j["status"] == "running" and "/" not in (j["worker"] or "/"),
               what="the worker process")
        if delay == 0.0:  # the solver process runs below the API's CPU priority (worker_nice, default 10)
            pid = int(s.job(job["id"])["worker"].split(":")[1])
            with open(f"/proc/{pid}/stat") as f:
                assert int(f.read().rsplit(")", 1)[1].split()[16]) == 10
        time.sleep(delay)
        assert s.job(job["id"])["progress"] is None  # still building: Ipopt has not started
        assert s.client.post(f"/v1/jobs/{job['id']}:cancel").status_code == 202
        end = s.wait_terminal(job["id"], timeout=60)
        assert end["status"] == "cancelled" and end["solver_status"] == "User_Requested_Stop", end
        assert end["progress"] is None and end["error"] is None and not end["result_available"]
        assert ts(end["finished_at"]) - ts(end["cancel_requested_at"]) < 6.0, (delay, end)
        assert results_of(s.db_url, job["id"]) == 0
    assert "killing worker" not in s.log_text()  # neither the cancel backstop nor the wall-time kill acted


def test_ipopt_wall_time_is_a_wall_time_failure(svc):
    job = svc.submit(tiny(2000, max_wall_time_s=1.0))
    end = svc.wait_terminal(job["id"])
    assert end["status"] == "failed" and end["error"]["reason"] == "wall_time"
    assert end["solver_status"] == "Maximum_WallTime_Exceeded" and end["result_available"]


def test_hard_wall_time_kill(service_factory):
    """Past ``max_wall_time_s + wall_time_grace_s`` the worker is killed (here: inside the NLP build)."""
    s = service_factory(wall_time_grace_s=0.5).start()
    job = s.submit(tiny(2000, max_wall_time_s=0.5))
    end = s.wait_terminal(job["id"])
    assert end["status"] == "failed" and end["error"]["reason"] == "wall_time", end
    assert "hard kill" in end["error"]["detail"] and end["attempts"] == 1 and not end["result_available"]


@pytest.mark.parametrize("cap_mb,preset", [(150, "paper-normal"), (500, "paper-fullbody")])
def test_memory_cap(service_factory, cap_mb, preset):
    """An address-space cap below what the problem needs (the full-body tiny job peaks at ~1.0 GB of
    address space, lower26's at ~0.65 GB).  At 500 MB CasADi's derivative construction of the full-body
    node functions fails with ``std::bad_alloc`` (caught in the worker); at 150 MB the worker process dies
    of an allocation it cannot catch (OpenBLAS gives up and exits; the supervisor reads it on the worker's
    stderr).  Either way the job fails at once with reason ``memory_limit`` naming the cap and its value,
    and is not retried."""
    s = service_factory(job_memory_mb=cap_mb).start()
    job = s.submit({**tiny(3), "preset": preset})
    end = s.wait_terminal(job["id"])
    assert end["status"] == "failed" and end["error"]["reason"] == "memory_limit", end
    assert end["error"]["limit_mb"] == cap_mb
    assert f"RUNPREDICT_JOB_MEMORY_MB = {cap_mb} MB" in end["error"]["detail"]
    assert "/" not in end["error"]["detail"].replace("std::bad_alloc", "")  # no source paths leak
    assert end["attempts"] == 1 and not end["result_available"]  # a limit is not retried
    assert results_of(s.db_url, job["id"]) == 0


def test_a_converging_job_succeeds_and_is_reused(svc):
    """The success path end to end: the paper's normal preset with the default options converges
    (tests/test_converged.py checks its physics); the job succeeds, and an identical request is answered
    from the stored result."""
    job = svc.submit({"preset": "paper-normal"})
    end = svc.wait_terminal(job["id"], timeout=1200)
    assert end["status"] == "succeeded" and end["error"] is None and end["solver_status"] == "Solve_Succeeded"
    res = svc.client.get(f"/v1/jobs/{job['id']}/result").json()
    assert res["solver"]["success"] is True and set(res) >= SOLVER_KEYS
    again = svc.submit({"preset": "paper-normal"})
    again = svc.wait_terminal(again["id"], timeout=60)
    assert again["status"] == "succeeded" and again["reused_from"] == job["id"]
