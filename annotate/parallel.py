"""Ordered, bounded parallel map over a stream of work batches (process pool).

The bag is read in the main process; batches of raw messages go to ``jobs``
worker processes (:func:`worker_pool`, one pool per run); results come back in
input order. At most ``2 * jobs`` batches are in flight, so a long bag never
piles up in memory. ``jobs <= 1`` runs inline (no processes), which is also
what tests and debuggers want.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing as mp
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")


def _noop() -> None:
    return None


@contextlib.contextmanager
def worker_pool(jobs: int) -> Iterator[ProcessPoolExecutor | None]:
    """A process pool for a whole run (None for ``jobs <= 1``), its workers started at once.

    Workers are forked here, before any progress-bar or reader thread exists, so no
    lock can be copied in a held state; one pool serves every pass of the run.
    """
    if jobs <= 1:
        yield None
        return
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
    try:
        ex.submit(_noop).result()   # with fork, the first submit starts all workers
        yield ex
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def ordered_map(fn: Callable[[T], R], items: Iterable[T], pool: ProcessPoolExecutor | None, jobs: int,
                in_flight_per_job: int = 2) -> Iterator[R]:
    """``map(fn, items)`` over the pool's workers, in order, with bounded look-ahead; inline without a pool."""
    if pool is None:
        for it in items:
            yield fn(it)
        return
    pending: collections.deque[Future] = collections.deque()
    try:
        for it in items:
            pending.append(pool.submit(fn, it))
            while len(pending) >= max(1, jobs) * in_flight_per_job:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()


def batched(items: Iterable[T], n: int) -> Iterator[list[T]]:
    batch: list[T] = []
    for it in items:
        batch.append(it)
        if len(batch) >= n:
            yield batch
            batch = []
    if batch:
        yield batch
