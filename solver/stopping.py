"""A cooperative stop for the long, pure-numerics stages of a solve.

``solver.solve.solve(should_stop=...)`` installs its check with :func:`stop_when` around the whole NLP build;
the stages that can take seconds (the transcription's node functions, the symbolic derivatives of each node
group, the initial guess's least-squares fit) call :func:`check` between their pieces, which raises
:class:`Stopped` once the check returns True.  A context variable rather than a parameter threaded through
every constructor: the stages stay callable on their own (no check installed: :func:`check` does nothing).

Granularity, measured on the full-body model (paper-fullbody on the coarsest grid, 2026-12-20, a host
~2x slower than 2026-12-12's): the pieces between two checks took at most 1.3 s (the last node group's
derivatives with the NLP assembly after them; ``sup_dyn``'s alone 1.1 s), where the whole derivative
construction they split took 4.6 s.
"""
from __future__ import annotations

import contextlib
import contextvars
from typing import Callable, Iterator, Optional

_should_stop: contextvars.ContextVar[Optional[Callable[[], bool]]] = contextvars.ContextVar("should_stop",
                                                                                           default=None)


class Stopped(Exception):
    """Raised by :func:`check` when the check installed by :func:`stop_when` returns True."""


@contextlib.contextmanager
def stop_when(should_stop: Optional[Callable[[], bool]]) -> Iterator[None]:
    """Within the block, :func:`check` asks ``should_stop()`` and raises :class:`Stopped` once it is True."""
    token = _should_stop.set(should_stop)
    try:
        yield
    finally:
        _should_stop.reset(token)


def check() -> None:
    fn = _should_stop.get()
    if fn is not None and fn():
        raise Stopped
