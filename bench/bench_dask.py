"""Dask executor benchmark (issue 5): throughput of a batch of solves with 1 and 2 Dask workers, and the
per-job overhead of the Dask path against the local process pool.

Starts, on loopback: a ``dask scheduler``, ``runpredict worker`` (``dask worker --nthreads 1``) with 1, then 2
worker processes, and one ``runpredict serve --executor dask``; then a ``runpredict serve`` with the local
pool (1 worker process) for the comparison.  Jobs are real solves (the service tests' tiny grid, L-BFGS, a
fixed iteration count, ``reuse_result: false``), so every job costs the same.

* throughput: ``--batch`` jobs submitted at once; wall time from the first POST to the last terminal state;
  after one warm-up job per Dask worker process (its first task imports CasADi);
* overhead: ``--serial`` jobs one at a time (Dask: in process isolation, the default, then in thread
  isolation on the same worker), per job ``finished_at - created_at - solve_seconds`` (the
  job's own timestamps; ``solve_seconds`` is ``solve()`` including the NLP build), split into *wait*
  (POST to claim) and *rest* (claim to terminal write, outside ``solve()``).

Nothing is asserted; the numbers go to ``bench/RESULTS.md`` between ``<!-- BEGIN dask -->`` and
``<!-- END dask -->``.  Every process started here is stopped (by its process group) at the end.

    .venv/bin/python bench/bench_dask.py [--batch 8] [--serial 4] [--max-iter 20] [--nice 0] [--no-write]
"""
from __future__ import annotations

import argparse
import datetime as dt
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))
from bench_service import free_port, parse_ts, tiny  # noqa: E402

RESULTS = ROOT / "bench" / "RESULTS.md"
BEGIN, END = "<!-- BEGIN dask -->", "<!-- END dask -->"
TERMINAL = {"succeeded", "failed", "cancelled"}
BIN = Path(sys.executable).parent


class Procs:
    """Processes in their own groups, killed together."""

    def __init__(self, workdir: Path, env: dict):
        self.workdir, self.env, self.procs = workdir, env, []

    def start(self, name: str, cmd: list[str], **env) -> subprocess.Popen:
        log = open(self.workdir / f"{name}.log", "w")
        p = subprocess.Popen(cmd, env={**self.env, **env}, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT,
                             start_new_session=True)
        self.procs.append(p)
        return p

    def kill(self, p: subprocess.Popen, sig=signal.SIGKILL) -> None:
        try:
            os.killpg(p.pid, sig)
        except ProcessLookupError:
            pass
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
        if p in self.procs:
            self.procs.remove(p)

    def kill_all(self) -> None:
        for p in list(self.procs):
            self.kill(p)


class Api:
    def __init__(self, port: int):
        self.client = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30)

    def ready(self, proc, timeout=90) -> "Api":
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            if proc.poll() is not None:
                raise RuntimeError("service exited")
            try:
                if self.client.get("/readyz").status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        raise RuntimeError("service not ready")

    def submit(self, body: dict) -> str:
        r = self.client.post("/v1/jobs", json=body)
        r.raise_for_status()
        return r.json()["id"]

    def wait(self, job_id: str, timeout: float = 600) -> dict:
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            j = self.client.get(f"/v1/jobs/{job_id}").json()
            if j["status"] in TERMINAL:
                return j
            time.sleep(0.05)
        raise RuntimeError(f"job {job_id} did not finish")


def serve(procs: Procs, name: str, db_url: str, *args: str, **env) -> tuple[subprocess.Popen, Api]:
    port = free_port()
    p = procs.start(name, [str(BIN / "runpredict"), "serve", "--port", str(port), "--database-url", db_url,
                           "--no-playback", "--log-level", "warning", *args],
                    RUNPREDICT_POLL_S="0.1", RUNPREDICT_SHUTDOWN_GRACE_S="0", **env)
    return p, Api(port).ready(p)


def job_body(args) -> dict:
    return {**tiny(args.max_iter), "reuse_result": False}


def batch(api: Api, args, n: int) -> dict:
    t0 = time.monotonic()
    ids = [api.submit(job_body(args)) for _ in range(n)]
    ends = [api.wait(i) for i in ids]
    wall = time.monotonic() - t0
    return {"n": n, "wall_s": wall, "jobs_per_min": 60 * n / wall,
            "solve_s": statistics.median(e["solve_seconds"] for e in ends),
            "statuses": sorted({e["solver_status"] or e["status"] for e in ends})}


def serial(api: Api, args, n: int) -> list[dict]:
    rows = []
    for _ in range(n):
        j = api.wait(api.submit(job_body(args)))
        c, s, f = (parse_ts(j[k]) for k in ("created_at", "started_at", "finished_at"))
        rows.append({"wait_s": s - c, "rest_s": f - s - j["solve_seconds"], "solve_s": j["solve_seconds"],
                     "overhead_s": f - c - j["solve_seconds"], "status": j["solver_status"] or j["status"]})
    return rows


def dask_phase(procs: Procs, db_url: str, args, n_workers: int) -> dict:
    from distributed import Client
    port = free_port()
    addr = f"tcp://127.0.0.1:{port}"
    sched = procs.start(f"scheduler-{n_workers}", [str(BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                                                   "--port", str(port), "--no-dashboard"])
    workers = procs.start(f"workers-{n_workers}", [str(BIN / "runpredict"), "worker", addr, "--nworkers",
                                                   str(n_workers), "--nice", str(args.nice), "--", "--host",
                                                   "127.0.0.1", "--no-dashboard", "--memory-limit", "0"])
    with Client(addr, timeout=60) as c:
        c.wait_for_workers(n_workers, timeout=120)
    svc, api = serve(procs, f"serve-dask-{n_workers}", db_url, "--executor", "dask", "--scheduler", addr)
    try:
        batch(api, args, n_workers)  # warm-up: one job per worker process (imports)
        out = {"batch": batch(api, args, args.batch)}
        if n_workers == 1:
            out["serial"] = serial(api, args, args.serial)
            procs.kill(svc, signal.SIGTERM)
            # the same worker, the attempt in its own thread (RUNPREDICT_DASK_ISOLATION=thread): no process start
            svc, api = serve(procs, "serve-dask-thread", db_url, "--executor", "dask", "--scheduler", addr,
                             "--dask-isolation", "thread")
            batch(api, args, 1)  # warm-up: the worker process imports the solver
            out["serial_thread"] = serial(api, args, args.serial)
        return out
    finally:
        procs.kill(svc, signal.SIGTERM)
        procs.kill(workers)
        procs.kill(sched)


def local_phase(procs: Procs, db_url: str, args) -> dict:
    svc, api = serve(procs, "serve-local", db_url, "--workers", "1", RUNPREDICT_WORKER_NICE=str(args.nice))
    try:
        return {"serial": serial(api, args, args.serial)}
    finally:
        procs.kill(svc, signal.SIGTERM)


def med(rows, k):
    return statistics.median(r[k] for r in rows)


def render(res: dict, args) -> str:
    import importlib.metadata as md
    b1, b2 = res["dask1"]["batch"], res["dask2"]["batch"]
    sd, sl = res["dask1"]["serial"], res["local"]["serial"]
    lines = [BEGIN, "## Dask executor: throughput with 1 and 2 workers, overhead against the local pool (issue 5)", "",
             f"Measured {res['when']} on {os.uname().nodename} ({os.cpu_count()} cores), dask/distributed "
             f"{md.version('distributed')}, database {res['db']}. Command: `{res['cmd']}`", "",
             f"Conditions: load average {res['load0'][0]:.2f} / {res['load0'][1]:.2f} / {res['load0'][2]:.2f} "
             f"(1/5/15 min) at the start, {res['load1'][0]:.2f} at the end"
             + (" — **the machine was not idle** (other work shared the 2 cores; every number here is a lower "
                "bound of throughput and an upper bound of overhead)." if res["load0"][0] > 1.0 else "."),
             f"Workers at nice {args.nice} (`runpredict worker --nice {args.nice}`, whose solver processes run at "
             f"its niceness; the local pool's solver processes at the same `RUNPREDICT_WORKER_NICE`).", "",
             f"Jobs: the service tests' tiny real solve (paper-normal, 5/5 control points, 8 support nodes, L-BFGS, "
             f"{args.max_iter} iterations, `reuse_result: false`), all alike.", "",
             "| Dask workers (`--nthreads 1`) | jobs | wall (s) | jobs / min | median solve_seconds | ratio | "
             "workers busy (jobs × median solve_seconds / (workers × wall)) |",
             "|---|---|---|---|---|---|---|",
             f"| 1 | {b1['n']} | {b1['wall_s']:.1f} | {b1['jobs_per_min']:.2f} | {b1['solve_s']:.2f} | 1 | "
             f"{b1['n'] * b1['solve_s'] / b1['wall_s']:.2f} |",
             f"| 2 | {b2['n']} | {b2['wall_s']:.1f} | {b2['jobs_per_min']:.2f} | {b2['solve_s']:.2f} | "
             f"{b2['jobs_per_min'] / b1['jobs_per_min']:.2f} | {b2['n'] * b2['solve_s'] / (2 * b2['wall_s']):.2f} |",
             "",
             "The ratio is bounded by the CPU the workers get: a solve's own time (`solve_seconds`) grows when "
             "other processes share the cores; *workers busy* near 1 says the executor kept every worker solving.",
             "",
             f"Per-job overhead, {args.serial} jobs one at a time (*wait*: POST to claim; *rest*: claim to the "
             "terminal write outside `solve()`: for the local pool a new process and its imports, for Dask the "
             "submission, the scheduler, result transfer and, in process isolation, the same new process and its "
             "imports; all: the result's terminal write):", "",
             "| path | median wait (s) | median rest (s) | median overhead (s) | median solve_seconds |",
             "|---|---|---|---|---|"]
    st = res["dask1"]["serial_thread"]
    for name, rows in (("local pool (1 worker process)", sl),
                       ("Dask, process isolation (the default: a solver process per job, 1 warm worker)", sd),
                       ("Dask, thread isolation (`--dask-isolation thread`, 1 warm worker)", st)):
        lines.append(f"| {name} | {med(rows, 'wait_s'):.3f} | {med(rows, 'rest_s'):.3f} | "
                     f"{med(rows, 'overhead_s'):.3f} | {med(rows, 'solve_s'):.2f} |")
    lines += ["", f"Dask path (process isolation) minus local pool: {med(sd, 'overhead_s') - med(sl, 'overhead_s'):+.3f} s "
              f"per job (median overhead); thread isolation minus local pool: "
              f"{med(st, 'overhead_s') - med(sl, 'overhead_s'):+.3f} s.", END]
    return "\n".join(lines)


def write_results(block: str, path: Path = RESULTS) -> None:
    text = path.read_text() if path.exists() else "# Benchmark results\n"
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + block + text[text.index(END) + len(END):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    path.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--batch", type=int, default=8, help="jobs per throughput batch")
    ap.add_argument("--serial", type=int, default=4, help="jobs one at a time, per path, for the overhead")
    ap.add_argument("--max-iter", type=int, default=20)
    ap.add_argument("--nice", type=int, default=0, help="niceness of the solver processes (both paths)")
    ap.add_argument("--database-url", help="default: a temporary SQLite file per phase")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    cmd = "python bench/bench_dask.py " + " ".join(argv if argv is not None else sys.argv[1:])
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for k in list(env):
        if k.startswith("RUNPREDICT_"):
            del env[k]
    res = {"when": dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%dT%H:%M"), "cmd": cmd.strip(),
           "load0": os.getloadavg()}
    with tempfile.TemporaryDirectory(prefix="bench-dask-") as d:
        d = Path(d)
        procs = Procs(d, env)
        url = (lambda name: args.database_url) if args.database_url else (lambda name: f"sqlite:///{d / name}.db")
        res["db"] = "PostgreSQL" if args.database_url and args.database_url.startswith("postgresql") else "SQLite"
        try:
            res["dask1"] = dask_phase(procs, url("dask1"), args, 1)
            print("dask 1:", res["dask1"], file=sys.stderr)
            res["dask2"] = dask_phase(procs, url("dask2"), args, 2)
            print("dask 2:", res["dask2"], file=sys.stderr)
            res["local"] = local_phase(procs, url("local"), args)
            print("local:", res["local"], file=sys.stderr)
        finally:
            procs.kill_all()
    res["load1"] = os.getloadavg()
    block = render(res, args)
    print(block)
    if not args.no_write:
        write_results(block)
        print(f"written to {RESULTS}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
