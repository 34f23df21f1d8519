"""Request dependencies: the store, and the caller's identity (bearer tokens)."""
from __future__ import annotations

import hashlib
import hmac

from fastapi import Request

from ..errors import Unauthorized
from ..store import Store


# Both dependencies are ``async def`` on purpose: they never block, and FastAPI would run a plain ``def``
# dependency in the thread pool (a thread hop per dependency per request: 2 of the 3 hops of a GET, measured
# in bench/bench_service.py).
async def get_store(request: Request) -> Store:
    return request.app.state.store


def owner_of_token(token: str) -> str:
    """Jobs are owned by a digest of the token (tokens themselves are never stored)."""
    return hashlib.sha256(token.encode()).hexdigest()[:32]


async def get_owner(request: Request) -> str:
    """``""`` when the service has no tokens; otherwise the caller's token must be one of them, and the
    caller sees only its own jobs."""
    tokens = request.app.state.settings.api_tokens
    if not tokens:
        return ""
    auth = request.headers.get("authorization", "")
    scheme, _, given = auth.partition(" ")
    if scheme.lower() == "bearer" and given:
        for t in tokens:
            if hmac.compare_digest(t.encode(), given.strip().encode()):
                return owner_of_token(t)
    raise Unauthorized("a valid bearer token is required (Authorization: Bearer <token>)",
                       headers={"WWW-Authenticate": 'Bearer realm="runpredict"'})
