"""Where episodes run: in this process, a local process pool (one worker per core), or Ray.

`--workers N` picks the local pool (N=1 runs in this process); `--workers ray` (or
`ray:ADDRESS` for an existing cluster) sends the same chunks, with the same seeds, to Ray
tasks, so the table is the same whatever the backend. Ray is an optional extra
(`pip install 'numerla[ray]'`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
import multiprocessing
from typing import Any

from runtime.applications.experiment.episodes import run_chunk
from runtime.applications.experiment.plan import EpisodeSpec

Chunk = list[EpisodeSpec]


@dataclass(frozen=True)
class Backend:
    kind: str  # "inline" | "pool" | "ray"
    workers: int = 1
    address: str | None = None

    @property
    def label(self) -> str:
        if self.kind == "ray":
            return f"ray ({self.address or 'local cluster'})"
        return f"{self.kind} x{self.workers}"


def parse_workers(text: str | None) -> Backend:
    """`None`/"auto" -> every core; "1" -> inline; "N" -> pool of N; "ray" / "ray:ADDRESS" -> Ray."""
    if text is None or text == "auto":
        n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        return Backend("inline" if n == 1 else "pool", n)
    if text == "ray" or text.startswith("ray:"):
        return Backend("ray", 0, text[4:] or None)
    try:
        n = int(text)
    except ValueError as exc:
        raise ValueError(f"--workers takes a number, 'auto', 'ray' or 'ray:ADDRESS', not {text!r}") from exc
    if n < 1:
        raise ValueError(f"--workers must be at least 1, not {n}")
    return Backend("inline" if n == 1 else "pool", n)


def run_chunks(backend: Backend, chunks: list[Chunk], rules: str | None) -> Iterator[list[dict[str, Any]]]:
    """Yield each chunk's results as it completes (order not guaranteed; callers sort)."""
    if backend.kind == "inline":
        for chunk in chunks:
            yield run_chunk(chunk, rules)
    elif backend.kind == "pool":
        yield from _run_pool(backend.workers, chunks, rules)
    elif backend.kind == "ray":
        yield from _run_ray(backend.address, chunks, rules)
    else:  # pragma: no cover - parse_workers never builds another kind
        raise ValueError(backend.kind)


def _init_worker() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _run_pool(workers: int, chunks: list[Chunk], rules: str | None) -> Iterator[list[dict[str, Any]]]:
    # spawn, not fork: the parent may have touched torch's thread pools, which fork does not survive.
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker) as pool:
        futures = [pool.submit(run_chunk, chunk, rules) for chunk in chunks]
        for fut in as_completed(futures):
            yield fut.result()


def _run_ray(address: str | None, chunks: list[Chunk], rules: str | None) -> Iterator[list[dict[str, Any]]]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("the Ray backend needs the optional extra: pip install 'numerla[ray]'") from exc
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        remote = ray.remote(num_cpus=1)(run_chunk)
        pending = [remote.remote(chunk, rules) for chunk in chunks]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield ray.get(ref)
    finally:
        if started_here:
            ray.shutdown()


