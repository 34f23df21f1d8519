"""Property-based fuzz of the OpenAPI schema (schemathesis): generated requests against the real app and
a real SQLite database (no workers) give no server error and no response that breaks the schema.

Not checked: ``positive_data_acceptance`` (schema-valid requests the gait formulas reject, e.g. a flight
time longer than the step, are a documented 422) and response time."""
from __future__ import annotations

import shutil
import tempfile

import pytest

schemathesis = pytest.importorskip("schemathesis")
from hypothesis import HealthCheck, settings  # noqa: E402
from fastapi.testclient import TestClient  # noqa: E402
from schemathesis.checks import not_a_server_error  # noqa: E402
from schemathesis.specs.openapi.checks import (content_type_conformance, response_schema_conformance,  # noqa: E402
                                               status_code_conformance)

from service.app import create_app  # noqa: E402
from service.settings import Settings  # noqa: E402


_DB = tempfile.mkdtemp(prefix="runpredict-fuzz-")
app = create_app(Settings(database_url=f"sqlite:///{_DB}/jobs.db", workers=0))  # no I/O until the lifespan
schema = schemathesis.openapi.from_asgi("/openapi.json", app)


@pytest.fixture(scope="module", autouse=True)
def running_app():
    with TestClient(app):  # runs the lifespan (database, migrations), then stays up for the fuzz
        yield
    shutil.rmtree(_DB, ignore_errors=True)


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors_and_no_schema_violations(case):
    if case.path.endswith("/events"):
        return  # an endless stream for a running job; its framing is tested in test_service_jobs
    case.call_and_validate(checks=[not_a_server_error, response_schema_conformance, status_code_conformance,
                                   content_type_conformance])
