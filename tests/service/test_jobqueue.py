"""The Slurm recipe of ``docs/scale-out.md`` run for real, minus Slurm: dask-jobqueue's ``SLURMCluster``
with the recipe's settings (``processes`` = ``cores``, a prologue that activates runpredict's virtual
environment and sets ``OPENBLAS_NUM_THREADS=1``, the scheduler in this process) submits its batch scripts
to a stand-in ``sbatch`` that runs each script as Slurm would on a node (in its own session; ``scancel``
ends it).  The workers those scripts start then solve a job submitted to a real ``runpredict serve
--executor dask`` replica on PostgreSQL.  What this cannot check: a real batch system's queueing,
accounting and node allocation (none here)."""
from __future__ import annotations

import os
import stat
import sys
import time
from pathlib import Path

import pytest

from svc_fixtures import converging, pg_url, service_factory  # noqa: F401

pytestmark = pytest.mark.slow
dask_jobqueue = pytest.importorskip("dask_jobqueue")

REPO = str(Path(__file__).resolve().parents[2])

SBATCH = """#!/bin/bash
# a stand-in for Slurm's sbatch on one machine: run the batch script in its own session, as a node would
# (dask-jobqueue deletes its script file once sbatch returns: run a copy, as Slurm keeps its own)
job="{logs}/job-$(date +%s%N)"
cp "$1" "$job.sh"
setsid bash "$job.sh" > "$job.log" 2>&1 < /dev/null &
echo "Submitted batch job $!"
"""
SCANCEL = """#!/bin/bash
for id in "$@"; do kill -TERM -- "-$id" 2>/dev/null || kill -TERM "$id" 2>/dev/null; done
exit 0
"""


def _script(path: Path, text: str) -> None:
    path.write_text(text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)


def test_the_slurm_recipe_starts_workers_that_solve_a_job(tmp_path, monkeypatch, pg_url, service_factory):
    bin_dir, logs = tmp_path / "bin", tmp_path / "jobs"
    bin_dir.mkdir()
    logs.mkdir()
    _script(bin_dir / "sbatch", SBATCH.format(logs=logs))
    _script(bin_dir / "scancel", SCANCEL)
    _script(bin_dir / "squeue", "#!/bin/bash\nexit 0\n")
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    venv = Path(sys.executable).parent.parent

    from dask_jobqueue import SLURMCluster
    from distributed import Client
    # the recipe's settings, sized for this machine (2 batch jobs of one single-threaded worker each)
    cluster = SLURMCluster(
        cores=1, processes=1, memory="4GB", walltime="00:30:00", queue="compute", account="my-lab",
        job_script_prologue=[f"source {venv}/bin/activate", "export OPENBLAS_NUM_THREADS=1",
                             f"export PYTHONPATH={REPO}"],   # this checkout (an installed runpredict needs no PYTHONPATH)
        scheduler_options={"host": "127.0.0.1", "dashboard_address": ":0"},
        worker_extra_args=["--host", "127.0.0.1"])
    try:
        script = cluster.job_script()
        for line in ("#SBATCH -p compute", "#SBATCH -A my-lab", "#SBATCH -t 00:30:00",
                     f"source {venv}/bin/activate", "export OPENBLAS_NUM_THREADS=1", "--nthreads 1"):
            assert line in script, script
        cluster.scale(jobs=2)
        with Client(cluster) as c:
            c.wait_for_workers(2, timeout=120)
            assert all(w["nthreads"] == 1 for w in c.scheduler_info()["workers"].values())

        s = service_factory(pg_url, executor="dask", scheduler=cluster.scheduler_address, lease_s=5).start()
        job = s.submit(converging(470))
        end = s.wait_terminal(job["id"], timeout=240)
        assert end["status"] == "succeeded" and end["solver_status"] == "Solve_Succeeded", end
        assert end["attempts"] == 1 and end["progress"]["iteration"] >= 10, end
        with Client(cluster.scheduler_address, timeout=30) as c:
            # the solve ran on one of the batch jobs' workers (the worker string names its address)
            assert any(addr in end["worker"] for addr in c.scheduler_info()["workers"]), end["worker"]
    finally:
        cluster.close()
    # scancel ended the batch jobs: no worker process of them is left
    deadline = time.monotonic() + 30
    while any("distributed.cli.dask_worker" in _cmdline(p) for p in _pids()):
        assert time.monotonic() < deadline, "batch-job workers still running after scancel"
        time.sleep(0.5)


def _pids() -> list[int]:
    return [int(p) for p in os.listdir("/proc") if p.isdigit()]


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""
