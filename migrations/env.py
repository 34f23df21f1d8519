"""Alembic environment: runs online against the connection handed over by ``service.migrate``."""
from __future__ import annotations

from alembic import context
from sqlalchemy import text

from service.db import make_engine
from service.models import Base

config = context.config
target_metadata = Base.metadata


def _run(connection):
    context.configure(connection=connection, target_metadata=target_metadata,
                      render_as_batch=connection.dialect.name == "sqlite")
    with context.begin_transaction():
        if connection.dialect.name == "postgresql":
            # two replicas starting together: one migrates, the other waits and then finds nothing to do
            connection.execute(text("SELECT pg_advisory_xact_lock(724031)"))
        context.run_migrations()


connection = config.attributes.get("connection")
if connection is not None:
    _run(connection)
else:
    engine = make_engine(config.get_main_option("sqlalchemy.url"))
    with engine.connect() as conn:
        _run(conn)
    engine.dispose()
