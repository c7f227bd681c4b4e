"""The cyclic garbage collector paused for a bulk job that builds a large acyclic structure.

The front end and the analyses allocate hundreds of thousands of short-lived objects (tokens, CST
and IR nodes, Fractions, numpy arrays) next to a growing live tree; each full collection rescans
that tree, which made the front end superlinear (40 % of `frontend.check` on 10,000 rules) and cost
~12 % of a 1000-rule analysis. Reference counting frees almost all of it (the trees hold no
cycles); the collector runs again after the job.

What a job leaves alive (the IR) is still scanned once by the first collection after it (about
10 % of `frontend.check`: 0.4 s at 10,000 rules). A one-shot process (`numerla lint`) declares
itself with `one_shot()`: then the survivors of each job are frozen (`gc.freeze`: moved where no
collection, not even the one at interpreter exit, scans them) instead. Not the default: in a
long-lived process (the language server) freezing would also keep any cyclic garbage of the
moment from ever being collected.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager
from typing import Iterator

_one_shot = False


def one_shot() -> None:
    """Declare this process one-shot: it exits after its report, so whatever a paused job leaves
    alive lives until then and is frozen rather than scanned by later collections."""
    global _one_shot
    _one_shot = True


@contextmanager
def paused() -> Iterator[None]:
    """Disable the cyclic collector inside the block (re-enabled after it if it was on)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            if _one_shot:
                gc.freeze()
            gc.enable()
