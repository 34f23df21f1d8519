"""The service compiles its presets' node derivatives in the background at start (Settings.precompile),
and the jobs solved afterwards run the compiled code (the result says so)."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from service.settings import Settings
from svc_fixtures import converging, service_factory  # noqa: F401


def test_precompile_setting_names_presets():
    assert Settings(precompile=" paper-normal ,paper-backpack").precompile == "paper-normal,paper-backpack"
    assert Settings(precompile="").precompile == ""
    with pytest.raises(ValueError, match="precompile: unknown preset"):
        Settings(precompile="paper-normal,marathon")


@pytest.mark.slow
def test_service_precompiles_and_jobs_use_it(service_factory, tmp_path):  # noqa: F811
    cache = tmp_path / "cache"
    svc = service_factory(precompile="paper-normal", cache_dir=str(cache)).start()
    # before the compilation is done, jobs run in the virtual machine (nothing waits for it)
    first = svc.submit(converging(501))
    t0 = time.monotonic()
    while time.monotonic() - t0 < 900 and not list((cache / "compiled").glob("[0-9a-f]*/sup_dyn_hess.so")):
        time.sleep(1)
    assert list((cache / "compiled").glob("[0-9a-f]*/sup_dyn_hess.so")), svc.log_text()
    assert "compiling the node derivatives of paper-normal" in svc.log_text()
    assert svc.wait_terminal(first["id"], timeout=300)["status"] == "succeeded"
    job = svc.submit(converging(502))            # same subject on the same grid: the compiled code
    assert svc.wait_terminal(job["id"], timeout=300)["status"] == "succeeded"
    res = svc.client.get(f"/v1/jobs/{job['id']}/result").json()
    assert res["solver"]["compiled"]["used"] is True
    keys = [d.name for d in (cache / "compiled").iterdir() if d.is_dir() and not d.name.startswith(".")]
    assert [res["solver"]["compiled"]["key"]] == keys


@pytest.mark.slow
def test_a_dask_worker_machine_precompiles_its_own_cache(tmp_path):
    """``runpredict worker`` compiles the presets into its machine's cache as ``serve`` does (the solves
    run on the worker machines under Dask); here the worker itself gives up on an unreachable scheduler."""
    cache, data = tmp_path / "cache", tmp_path / "data"
    env = dict(os.environ, RUNPREDICT_PRECOMPILE="paper-normal", RUNPREDICT_CACHE_DIR=str(cache),
               RUNPREDICT_DATA_DIR=str(data))
    p = subprocess.run([sys.executable, "-m", "runpredict.cli", "worker", "tcp://127.0.0.1:9", "--death-timeout", "2"],
                       env=env, capture_output=True, text=True, timeout=120)
    assert "compiling the node derivatives of paper-normal" in p.stderr, p.stderr[-3000:]
    t0 = time.monotonic()
    while time.monotonic() - t0 < 900 and '"compiled": true' not in _read(data / "precompile.log"):
        time.sleep(1)
    assert '"compiled": true' in _read(data / "precompile.log")
    assert list((cache / "compiled").glob("[0-9a-f]*/sup_dyn_hess.so"))


def _read(path) -> str:
    try:
        return path.read_text()
    except FileNotFoundError:
        return ""
