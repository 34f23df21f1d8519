"""Operations: ``/healthz`` (the process answers), ``/readyz`` (database reachable, workers alive),
``/metrics`` (Prometheus text format; counts come from the database, so every replica reports the same)."""
from __future__ import annotations

from fastapi import APIRouter, Request, Response
from prometheus_client import CollectorRegistry, generate_latest
from prometheus_client.core import GaugeMetricFamily, HistogramMetricFamily
from prometheus_client.exposition import CONTENT_TYPE_LATEST
from starlette.concurrency import run_in_threadpool

from ..errors import problem_response

router = APIRouter(tags=["operations"])

SOLVE_BUCKETS_S = (1, 5, 10, 30, 60, 120, 300, 600, 1200, 1800, 3600, float("inf"))


@router.get("/healthz", summary="liveness")
def healthz():
    return {"status": "ok"}


@router.get("/readyz", summary="readiness: database reachable, workers alive")
def readyz(request: Request):
    store, pool = request.app.state.store, request.app.state.pool
    checks = {}
    try:
        store.ping()
        checks["database"] = "ok"
    except Exception:
        checks["database"] = "unreachable"
    want = request.app.state.settings.workers if pool is None else pool.capacity()
    checks["workers"] = ("ok" if pool is None or pool.alive() else "stopped") if want or pool else "none configured"
    if checks["database"] != "ok" or checks["workers"] == "stopped":
        return problem_response(503, "Service unavailable", f"not ready: {checks}", "not-ready", "/readyz",
                                checks=checks)
    return {"status": "ready", "checks": checks, "workers": want,
            "busy": len(pool.running_pids()) if pool else 0}


class _JobCollector:
    def __init__(self, app):
        self.app = app

    def collect(self):
        store, pool = self.app.state.store, self.app.state.pool
        counts = store.counts()
        g = GaugeMetricFamily("runpredict_jobs", "jobs by status", labels=["status"])
        for s, n in counts.items():
            g.add_metric([s], n)
        yield g
        yield GaugeMetricFamily("runpredict_queue_depth", "jobs waiting for a worker", value=counts["queued"])
        yield GaugeMetricFamily("runpredict_workers", "solver slots: this replica's worker processes, or the "
                                "Dask cluster's threads with executor dask",
                                value=pool.capacity() if pool else self.app.state.settings.workers)
        yield GaugeMetricFamily("runpredict_workers_busy", "solver worker processes running (this replica)",
                                value=len(pool.running_pids()) if pool else 0)
        secs = sorted(store.solve_seconds())
        buckets, i = [], 0
        for b in SOLVE_BUCKETS_S:
            while i < len(secs) and secs[i] <= b:
                i += 1
            buckets.append(("+Inf" if b == float("inf") else f"{b:g}", i))
        yield HistogramMetricFamily("runpredict_solve_seconds", "solve time of finished attempts (NLP build "
                                    "included)", buckets=buckets, sum_value=sum(secs))


@router.get("/metrics", summary="Prometheus metrics", response_class=Response)
async def metrics(request: Request):
    app = request.app
    if not hasattr(app.state, "metrics_registry"):
        reg = CollectorRegistry(auto_describe=False)
        reg.register(_JobCollector(app))
        app.state.metrics_registry = reg
    data = await run_in_threadpool(generate_latest, app.state.metrics_registry)
    return Response(data, media_type=CONTENT_TYPE_LATEST)
