"""How a browser tab says which job it shows.

A viser client handle does not expose the page's URL, but viser's page takes the websocket URL from
its ``?websocket=`` query parameter, and the websocket request's *path* reaches the server.  So the
API redirects ``GET /v1/jobs/{id}/playback`` to::

    http://HOST:PLAYBACK_PORT/?websocket=ws://HOST:PLAYBACK_PORT/job/<id>[/compare/<id2>][/plots/spine]

and the playback server reads the path of each new connection.  The link is stable: reload, bookmark
or a second tab (each tab is a new client with its own scene) show the same job.

With API tokens (``RUNPREDICT_API_TOKENS``) jobs belong to a token, so the path is a signed ticket
instead, ``/ticket/<payload>.<hmac>``, issued by the (authenticated) API: it names the owner, the job
and what to compare, and expires after ``playback_ticket_ttl_s``; the page then says so.  The key is
random per service process (a restart invalidates tickets, not plain links).
"""
from __future__ import annotations

import base64
import hashlib
import hmac
import json
import secrets
import time
from dataclasses import dataclass
from typing import Optional
from urllib.parse import unquote


@dataclass(frozen=True)
class Selection:
    job: Optional[str] = None
    compare: Optional[str] = None
    plots: Optional[str] = None          # "spine": open the plots on the spine angles (paper Fig. 14)
    owner: Optional[str] = None          # None: any owner (the service has no tokens)
    error: Optional[str] = None          # why the path was refused


def selection_path(job: str, compare: Optional[str] = None, plots: Optional[str] = None) -> str:
    path = f"/job/{job}"
    if compare:
        path += f"/compare/{compare}"
    if plots:
        path += f"/plots/{plots}"
    return path


def _parse_plain(parts: list[str]) -> Selection:
    kv = dict(zip(parts[0::2], parts[1::2]))
    return Selection(job=kv.get("job"), compare=kv.get("compare"), plots=kv.get("plots"))


class Tickets:
    def __init__(self, ttl_s: float, key: Optional[bytes] = None, now=time.time):
        self.ttl_s, self.key, self.now = ttl_s, key or secrets.token_bytes(32), now

    def _sig(self, payload: str) -> str:
        return base64.urlsafe_b64encode(hmac.new(self.key, payload.encode(), hashlib.sha256).digest()[:18]).decode()

    def issue(self, owner: str, job: str, compare: Optional[str] = None, plots: Optional[str] = None) -> str:
        body = {"o": owner, "j": job, "c": compare, "p": plots, "e": round(self.now() + self.ttl_s)}
        payload = base64.urlsafe_b64encode(json.dumps(body, separators=(",", ":")).encode()).decode().rstrip("=")
        return f"/ticket/{payload}.{self._sig(payload)}"

    def parse(self, path: Optional[str], tokens_required: bool) -> Selection:
        """The selection a websocket path asks for (``Selection()`` for none)."""
        path = unquote((path or "/").split("?")[0])
        parts = [p for p in path.split("/") if p]
        if not parts:
            return Selection()
        if parts[0] == "ticket" and len(parts) == 2:
            payload, _, sig = parts[1].partition(".")
            if not hmac.compare_digest(sig, self._sig(payload)):
                return Selection(error="this playback link is not valid (or the service was restarted): open "
                                       "the job's playback again from the API")
            body = json.loads(base64.urlsafe_b64decode(payload + "=" * (-len(payload) % 4)))
            if body["e"] < self.now():
                return Selection(job=body["j"], error="this playback link has expired: open "
                                                      f"/v1/jobs/{body['j']}/playback again")
            return Selection(job=body["j"], compare=body.get("c"), plots=body.get("p"), owner=body["o"])
        if tokens_required:
            return Selection(error="this service requires API tokens: open a job's playback through the API "
                                   "(GET /v1/jobs/{id}/playback with your token)")
        if parts[0] == "job":
            return _parse_plain(parts)
        return Selection(error=f"unknown playback path {path!r}")
