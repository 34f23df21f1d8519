"""The command-line clients against a real service: ``submit --wait`` (follows the SSE stream),
``status``, ``result``; and ``db upgrade``."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from svc_fixtures import service_factory  # noqa: F401 (fixture)

pytestmark = pytest.mark.slow


def rp(*args, **kw):
    return subprocess.run([sys.executable, "-m", "runpredict.cli", *args], capture_output=True, text=True,
                          timeout=300, **kw)


def test_submit_wait_status_result(service_factory, tmp_path):
    s = service_factory().start()
    out = tmp_path / "r.json"
    r = rp("submit", "--preset", "paper-normal", "--max-iter", "2", "--hessian", "limited-memory", "--n-ctrl-support",
           "5", "--n-ctrl-flight", "5", "--n-support-nodes", "8", "--wait",
           "-o", str(out), "--url", s.url)
    assert r.returncode == 3, r.stderr  # like `solve`: 3 = not converged, the result is still there
    job_id = r.stdout.split()[0]
    assert "iter" in r.stderr and "failed" in r.stderr  # progress and the end state from the stream
    res = json.loads(out.read_text())
    assert res["solver"]["status"] == "Maximum_Iterations_Exceeded" and res["request"]["options"]["max_iter"] == 2
    st = rp("status", job_id, "--url", s.url)
    assert st.returncode == 0 and json.loads(st.stdout)["status"] == "failed"
    again = tmp_path / "again.json"
    assert rp("result", job_id, "-o", str(again), "--url", s.url).returncode == 3
    assert json.loads(again.read_text()) == res
    bad = rp("submit", "--preset", "paper-normal", "--speed-mps", "12", "--url", s.url)
    assert bad.returncode == 2 and "speed_mps" in bad.stderr


def test_db_upgrade(tmp_path):
    url = f"sqlite:///{tmp_path / 'x.db'}"
    r = rp("db", "upgrade", "--database-url", url)
    assert r.returncode == 0 and "revision 0001" in r.stdout
    assert rp("db", "upgrade", "--database-url", url).returncode == 0  # idempotent
