"""The runpredict job service: REST submit-and-poll over a durable queue in the database and a pool of
solver worker processes.  ``create_app(settings)`` builds the FastAPI app; ``runpredict serve`` runs it.

Modules: ``settings`` (RUNPREDICT_* configuration), ``models`` (tables and job states), ``db`` (SQLite
and PostgreSQL engines), ``store`` (the queue: claims, leases, fencing), ``worker`` (one attempt in its
own process, or one Dask task), ``jobproc`` (that process started, watched and killed, for both
executors), ``pool`` (the local executor), ``dask_executor`` (the Dask executor:
tasks on a Dask distributed cluster, ``docs/scale-out.md``), ``outcome`` (solver status -> job state), ``convert`` and
``schemas`` (wire types), ``api`` (routes), ``errors`` (problem+json), ``migrate``, ``cli``.
"""
__all__ = ["create_app", "Settings"]


def __getattr__(name):  # lazy: `runpredict solve` must not pay for importing the web stack
    if name == "create_app":
        from .app import create_app
        return create_app
    if name == "Settings":
        from .settings import Settings
        return Settings
    raise AttributeError(name)
