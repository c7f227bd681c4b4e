"""A wall-clock deadline that long loops check cooperatively: `numerla lint --timeout` over the
whole file, front end and the compiled function for witness replays included.

`bounded(deadline)` sets the deadline (a `time.monotonic()` value) for the code it wraps; `check`
raises `DeadlineExceeded` once it has passed, and does nothing outside `bounded` (the LSP, `fmt`,
`compile` and the tests run unbounded). The deadline is a context variable, not an argument, so
the front end's loops (lexer, parser, lowering) and the compiler need one line each and no new
parameter. Why not a signal or a thread: `SIGALRM` works only in the main thread (lint also runs
in worker processes' threads and in the LSP), and a thread cannot be stopped in Python; a
cooperative check costs one clock read per item.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Iterator

_deadline: ContextVar[float | None] = ContextVar("numerla_deadline", default=None)


class DeadlineExceeded(Exception):
    """The deadline passed while `stage` ("the front end", "compiling the rules") was running."""

    def __init__(self, stage: str):
        super().__init__(f"the time-out ran out in {stage}")
        self.stage = stage


@contextmanager
def bounded(deadline: float | None) -> Iterator[None]:
    """Within the block, `check` raises once `time.monotonic()` passes `deadline` (None: never)."""
    token = _deadline.set(deadline)
    try:
        yield
    finally:
        _deadline.reset(token)


def check(stage: str) -> None:
    """Raise `DeadlineExceeded(stage)` if the current deadline has passed."""
    d = _deadline.get()
    if d is not None and time.monotonic() > d:
        raise DeadlineExceeded(stage)


def remaining() -> float | None:
    """Seconds left before the current deadline (None outside `bounded`)."""
    d = _deadline.get()
    return None if d is None else d - time.monotonic()
