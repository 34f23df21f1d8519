"""Fixtures for the service tests: databases (SQLite file and a private PostgreSQL schema), and real
``runpredict serve`` processes with real solver worker processes.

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
