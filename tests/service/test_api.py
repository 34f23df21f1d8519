"""The HTTP API against the real app and a real SQLite database, with no workers (nothing is solved
here): bad input never enqueues, problem+json everywhere, idempotency, ETag, pagination, cancel of a
queued job, bearer tokens."""
from __future__ import annotations

import errno
import json
import math

import pytest
from fastapi.testclient import TestClient

from service.app import create_app
from service.outcome import classify, out_of_memory, out_of_memory_text
from service.settings import Settings

TINY = {"preset": "paper-normal", "options": {"max_iter": 3, "hessian": "limited-memory"}}
from svc_fixtures import sqlite_url  # noqa: F401 (fixture)


@pytest.fixture
def client(sqlite_url):
    with TestClient(create_app(Settings(database_url=sqlite_url, workers=0, job_wall_time_s=1800))) as c:
        yield c


def njobs(c):
    return c.app.state.store.counts()


def assert_problem(r, status, field=None):
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    p = r.json()
    assert {"type", "title", "status"} <= set(p) and p["status"] == status
    assert "Traceback" not in r.text and "/work/" not in r.text and ".py" not in r.text
    if field is not None:
        assert p["field"] == field, p
        assert any(e["field"] == field for e in p["errors"])
    return p


BAD = [
    ({"preset": "paper-normal", "colour": "red"}, "colour", None),
    ({"preset": "paper-normal", "speed_mps": "fast"}, "speed_mps", None),
    ({"speed_mps": 3.0, "model": "lower26"}, "subject", None),
    ({"subject": {"height_m": 1.8, "mass_kg": 70}, "speed_mps": 3.0, "model": "lower26"}, "subject.sex", None),
    ({"preset": "paper-normal", "speed_mps": 12}, "speed_mps", {"ge": 1.5, "le": 7.0}),
    ({"preset": "paper-normal", "speed_mps": 0.5}, "speed_mps", {"ge": 1.5, "le": 7.0}),
    ({"preset": "paper-normal", "subject": {"height_m": 0.5}}, "subject.height_m", {"ge": 1.4, "le": 2.1}),
    ({"preset": "paper-normal", "subject": {"mass_kg": 400}}, "subject.mass_kg", {"ge": 40.0, "le": 150.0}),
    ({"preset": "paper-normal", "backpack_kg": -3}, "backpack_kg", {"ge": 0.0, "le": 40.0}),
    ({"preset": "paper-normal", "options": {"n_samples": 1_000_000}}, "options.n_samples", {"ge": 51, "le": 201}),
    ({"preset": "paper-normal", "options": {"n_ctrl_support": 1_000_000}}, "options.n_ctrl_support", None),
    ({"preset": "paper-normal", "options": {"max_wall_time_s": 7000}}, "options.max_wall_time_s",
     {"gt": 0, "le": 1800.0}),
    ({"preset": "paper-normal", "speed_mps": 2, "flight_time_s": 0.5}, "support_time_s", None),  # gait formulas
    ({"preset": "paper-olympic"}, "preset", None),
    ({"preset": "paper-normal", "model": "quadruped"}, "model", None),
    ([1, 2, 3], "body", None),
]


@pytest.mark.parametrize("body, field, allowed", BAD)
def test_bad_input_is_a_422_naming_the_field_and_nothing_is_enqueued(client, body, field, allowed):
    p = assert_problem(client.post("/v1/jobs", json=body), 422, field)
    if allowed is not None:
        err = next(e for e in p["errors"] if e["field"] == field)
        assert err["allowed"] == allowed
    assert field in p["detail"]
    assert sum(njobs(client).values()) == 0


@pytest.mark.parametrize("raw, field", [
    (b'{"preset": "paper-normal", "speed_mps": NaN}', "speed_mps"),
    (b'{"preset": "paper-normal", "backpack_kg": Infinity}', "backpack_kg"),
    (b'{"preset": "paper-normal", "subject": {"mass_kg": -Infinity}}', "subject.mass_kg"),
    (b'{"preset": "paper-normal",', "body"),
])
def test_nan_infinity_and_broken_json(client, raw, field):
    assert_problem(client.post("/v1/jobs", content=raw, headers={"content-type": "application/json"}), 422, field)
    assert sum(njobs(client).values()) == 0


def test_body_size_limit(client):
    big = json.dumps({**TINY, "pad": "x" * 70_000})
    assert_problem(client.post("/v1/jobs", content=big, headers={"content-type": "application/json"}), 413)

    def chunks():  # no Content-Length: counted while streaming
        for _ in range(20):
            yield b" " * 8192
    assert_problem(client.post("/v1/jobs", content=chunks(), headers={"content-type": "application/json"}), 413)
    assert sum(njobs(client).values()) == 0


def test_submit_get_etag_and_404(client):
    r = client.post("/v1/jobs", json=TINY)
    assert r.status_code == 202
    job = r.json()
    assert r.headers["location"] == f"/v1/jobs/{job['id']}"
    assert job["status"] == "queued" and job["attempts"] == 0 and job["request"]["options"]["max_iter"] == 3
    assert job["request"]["speed_mps"] == 2.0  # the preset, normalized into the full request
    g = client.get(f"/v1/jobs/{job['id']}")
    assert g.status_code == 200 and g.json() == job
    etag = g.headers["etag"]
    n = client.get(f"/v1/jobs/{job['id']}", headers={"If-None-Match": etag})
    assert n.status_code == 304 and n.content == b""
    assert client.get(f"/v1/jobs/{job['id']}", headers={"If-None-Match": '"other"'}).status_code == 200
    assert_problem(client.get("/v1/jobs/00000000-0000-4000-8000-000000000000"), 404)
    assert_problem(client.get("/v1/jobs/not-a-uuid"), 404)
    assert_problem(client.get("/v1/jobs/00000000-0000-4000-8000-000000000000/result"), 404)
    p = assert_problem(client.get(f"/v1/jobs/{job['id']}/result"), 409)
    assert p["job_status"] == "queued"
    assert_problem(client.delete(f"/v1/jobs/{job['id']}"), 405)
    assert_problem(client.get("/v2/nothing"), 404)


def test_cancel_queued_at_once(client):
    job = client.post("/v1/jobs", json=TINY).json()
    r = client.post(f"/v1/jobs/{job['id']}:cancel")
    assert r.status_code == 200 and r.json()["status"] == "cancelled"
    assert client.post(f"/v1/jobs/{job['id']}:cancel").json()["status"] == "cancelled"  # idempotent
    assert_problem(client.get(f"/v1/jobs/{job['id']}/result"), 409)
    with client.stream("GET", f"/v1/jobs/{job['id']}/events") as s:  # the stream ends at the terminal state
        text = "".join(s.iter_text())
    assert "event: state" in text and '"cancelled"' in text
    assert_problem(client.post("/v1/jobs/00000000-0000-4000-8000-000000000000:cancel"), 404)


def test_idempotency_key(client):
    h = {"Idempotency-Key": "abc-1"}
    a = client.post("/v1/jobs", json=TINY, headers=h)
    # the same request, spelled differently (an explicit default), normalizes to the same problem
    b = client.post("/v1/jobs", json={**TINY, "backpack_kg": 0.0}, headers=h)
    assert a.status_code == b.status_code == 202
    assert a.json()["id"] == b.json()["id"] and b.headers["idempotent-replayed"] == "true"
    assert_problem(client.post("/v1/jobs", json={**TINY, "speed_mps": 3.0}, headers=h), 422, "Idempotency-Key")
    c = client.post("/v1/jobs", json=TINY, headers={"Idempotency-Key": "abc-2"})
    assert c.json()["id"] != a.json()["id"]
    assert njobs(client)["queued"] == 2


def test_list_pagination_and_filter(client):
    ids = [client.post("/v1/jobs", json=TINY).json()["id"] for _ in range(5)]
    client.post(f"/v1/jobs/{ids[0]}:cancel")
    seen, token = [], None
    while True:
        params = {"page_size": 2, **({"page_token": token} if token else {})}
        page = client.get("/v1/jobs", params=params).json()
        seen += [j["id"] for j in page["jobs"]]
        token = page["next_page_token"]
        if not token:
            break
    assert seen == ids[::-1]
    only = client.get("/v1/jobs", params={"status": "cancelled"}).json()["jobs"]
    assert [j["id"] for j in only] == [ids[0]]
    both = client.get("/v1/jobs", params=[("status", "cancelled"), ("status", "queued")]).json()["jobs"]
    assert len(both) == 5
    assert_problem(client.get("/v1/jobs", params={"page_token": "nonsense"}), 422, "page_token")
    assert_problem(client.get("/v1/jobs", params={"page_size": 0}), 422, "page_size")
    assert_problem(client.get("/v1/jobs", params={"status": "exploded"}), 422)


def test_ops_endpoints(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    assert client.get("/readyz").status_code == 200
    client.post("/v1/jobs", json=TINY)
    m = client.get("/metrics")
    assert m.status_code == 200 and 'runpredict_jobs{status="queued"} 1.0' in m.text
    assert "runpredict_queue_depth 1.0" in m.text and "runpredict_solve_seconds_bucket" in m.text
    spec = client.get("/openapi.json").json()
    assert {"/v1/jobs", "/v1/jobs/{job_id}", "/v1/jobs/{job_id}:cancel", "/v1/jobs/{job_id}/events",
            "/v1/jobs/{job_id}/result", "/healthz", "/readyz", "/metrics"} <= set(spec["paths"])
    speed = spec["components"]["schemas"]["JobCreate"]["properties"]["speed_mps"]["anyOf"][0]
    assert speed["minimum"] == 1.5 and speed["maximum"] == 7.0  # the solver's ranges, documented
    assert client.get("/docs").status_code == 200


def test_bearer_tokens_separate_owners(sqlite_url):
    app = create_app(Settings(database_url=sqlite_url, workers=0, api_tokens="tok-a,tok-b"))
    with TestClient(app) as c:
        r = c.post("/v1/jobs", json=TINY)
        assert_problem(r, 401)
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert_problem(c.get("/v1/jobs", headers={"Authorization": "Bearer wrong"}), 401)
        a = {"Authorization": "Bearer tok-a"}
        b = {"Authorization": "Bearer tok-b"}
        job = c.post("/v1/jobs", json=TINY, headers=a).json()
        assert c.get(f"/v1/jobs/{job['id']}", headers=a).status_code == 200
        assert_problem(c.get(f"/v1/jobs/{job['id']}", headers=b), 404)
        # the GET route resolves no FastAPI dependencies (service/api/jobs.py, lean_router): it checks itself
        assert_problem(c.get(f"/v1/jobs/{job['id']}"), 401)
        assert_problem(c.get(f"/v1/jobs/{job['id']}", headers={"Authorization": "Bearer wrong"}), 401)
        assert_problem(c.post(f"/v1/jobs/{job['id']}:cancel", headers=b), 404)
        assert_problem(c.get(f"/v1/jobs/{job['id']}/events", headers=b), 404)
        assert c.get("/v1/jobs", headers=b).json()["jobs"] == []
        assert len(c.get("/v1/jobs", headers=a).json()["jobs"]) == 1
        assert c.get("/healthz").status_code == 200  # operations stay open


def test_settings_from_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("RUNPREDICT_API_TOKENS", "x, y")
    monkeypatch.setenv("RUNPREDICT_WORKERS", "2")
    monkeypatch.setenv("RUNPREDICT_DATA_DIR", str(tmp_path))
    s = Settings(port=9000)
    assert s.api_tokens == ("x", "y") and s.workers == 2 and s.port == 9000 and s.host == "127.0.0.1"
    assert s.url == f"sqlite:///{tmp_path / 'runpredict.db'}"


@pytest.mark.parametrize("solver, kw, status, reason", [
    ({"success": True, "status": "Solve_Succeeded"}, {}, "succeeded", None),
    ({"success": True, "status": "Solved_To_Acceptable_Level"}, {}, "succeeded", None),
    ({"success": False, "status": "Maximum_Iterations_Exceeded"}, {}, "failed", "solver"),
    ({"success": False, "status": "Infeasible_Problem_Detected"}, {}, "failed", "solver"),
    ({"success": False, "status": "Maximum_WallTime_Exceeded"}, {"max_wall_time_s": 5}, "failed", "wall_time"),
    ({"success": False, "status": "Insufficient_Memory"}, {"memory_limit_mb": 512}, "failed", "memory_limit"),
    ({"success": False, "status": "User_Requested_Stop"}, {"cancelled": True}, "cancelled", None),
])
def test_outcome_mapping(solver, kw, status, reason):
    """The same function maps every stored solver status, the converged one included."""
    got, err = classify(solver, **kw)
    assert got == status and (err or {}).get("reason") == reason
    if err:
        assert err["solver_status"] == solver["status"] and err["detail"]
    if reason == "memory_limit":
        assert err["limit_mb"] == 512 and "RUNPREDICT_JOB_MEMORY_MB = 512 MB" in err["detail"]


def _chained(outer, inner):
    try:
        try:
            raise inner
        except BaseException:
            raise outer
    except BaseException as e:
        return e


@pytest.mark.parametrize("exc, oom", [
    (MemoryError(), True),
    # CasADi's own text when the address-space cap is hit in the NLP build (seen with a 300 MB cap)
    (RuntimeError("Error in Function::Function for 'jac_helper' [SXFunction] at .../casadi/core/function.cpp:245:\n"
                  ".../casadi/core/function_internal.cpp:156: Error calling SXFunction::init for 'jac_helper':\n"
                  "std::bad_alloc"), True),
    (ImportError("libcasadi.so.3.7: failed to map segment from shared object"), True),  # seen with 200 MB
    (OSError(errno.ENOMEM, "Cannot allocate memory"), True),
    (_chained(ValueError("while building"), MemoryError()), True),
    (RuntimeError(".../casadi/core/function.cpp: Invalid option 'foo'"), False),
    (ValueError("bad allocation table"), False),
    (OSError(errno.ENOENT, "No such file"), False),
])
def test_out_of_memory_is_told_by_the_exception(exc, oom):
    assert out_of_memory(exc) is oom


@pytest.mark.parametrize("tail, oom", [
    ("Memory allocation still failed after 10 retries, giving up.\n", True),     # OpenBLAS, at 150 MB
    ("Traceback (most recent call last):\n...\nMemoryError\n", True),
    # the watchdog thread of a worker at its cap (seen at 150 MB under a Dask task: its stack not mapped)
    ("    _start_new_thread(self._bootstrap, ())\nRuntimeError: can't start new thread\n", True),
    ("Traceback (most recent call last):\n...\nKeyError: 'x'\n", False),
])
def test_out_of_memory_is_told_by_the_stderr_tail(tail, oom):
    assert out_of_memory_text(tail) is oom
