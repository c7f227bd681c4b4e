"""The cyclic garbage collector paused for a bulk job that builds a large acyclic structure.

The front end and the analyses allocate hundreds of thousands of short-lived objects (tokens, CST
and IR nodes, Fractions, numpy arrays) next to a growing live tree; each full collection rescans
that tree, which made the front end superlinear (40 % of `frontend.check` on 10,000 rules) and cost
~12 % of a 1000-rule analysis. Reference counting frees almost all of it (the trees hold no
cycles); the collector runs again after the job.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator


@contextmanager
def paused() -> Iterator[None]:
    """Disable the cyclic collector inside the block (re-enabled after it if it was on)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
