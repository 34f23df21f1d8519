"""Alembic migrations of the job service's database (applied at start-up and by ``runpredict db upgrade``)."""
