"""Ordered, bounded parallel map over a stream of work batches (process pool).

The bag is read in the main process; batches of raw messages go to ``jobs``
worker processes; results come back in input order. At most ``2 * jobs``
batches are in flight, so a long bag never piles up in memory. ``jobs <= 1``
runs inline (no processes), which is also what tests and debuggers want.
"""

from __future__ import annotations

import collections
import multiprocessing as mp
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Callable, Iterable, Iterator, TypeVar

T = TypeVar("T")
R = TypeVar("R")


def ordered_map(fn: Callable[[T], R], items: Iterable[T], jobs: int, in_flight_per_job: int = 2) -> Iterator[R]:
    """``map(fn, items)`` over ``jobs`` processes, in order, with bounded look-ahead."""
    if jobs <= 1:
        for it in items:
            yield fn(it)
        return
    # fork: workers start in milliseconds and inherit the imported modules (Linux);
    # the pool is created before any bag reader thread exists in this call
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    ex = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx)
    pending: collections.deque[Future] = collections.deque()
    try:
        for it in items:
            pending.append(ex.submit(fn, it))
            while len(pending) >= jobs * in_flight_per_job:
                yield pending.popleft().result()
        while pending:
            yield pending.popleft().result()
    finally:
        for f in pending:
            f.cancel()
        ex.shutdown(wait=True, cancel_futures=True)


def batched(items: Iterable[T], n: int) -> Iterator[list[T]]:
    batch: list[T] = []
    for it in items:
        batch.append(it)
        if len(batch) >= n:
            yield batch
            batch = []
    if batch:
        yield batch
