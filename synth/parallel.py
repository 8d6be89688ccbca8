"""Local worker processes, shared by the stages that fan work out (datasets, features).

Spawned, not forked: safe whatever threads the parent holds (BLAS pools, a
Dask client), and the default start method to be.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any


def worker_count(workers: int | None, n_jobs: int) -> int:
    """Processes to use: ``workers`` (default: the usable cores), at most ``n_jobs``."""
    if workers is None:
        try:
            workers = len(os.sched_getaffinity(0))
        except AttributeError:  # not on Linux
            workers = os.cpu_count() or 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r} must be a whole number >= 1")
    return max(1, min(workers, n_jobs))


def _pool(workers: int) -> ProcessPoolExecutor:
    """A spawning pool (see the module docstring for why not fork)."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def run_unordered(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int) -> Iterable[Any]:
    """Yield ``fn(job)`` for every job as each finishes; in this process when workers == 1.

    On any error the remaining jobs are cancelled and the error is raised.
    """
    if workers == 1:
        for job in jobs:
            yield fn(job)
        return
    with _pool(workers) as pool:
        futures = [pool.submit(fn, job) for job in jobs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def run_ordered(fn: Callable[[Any], Any], jobs: Sequence[Any], workers: int) -> Iterable[Any]:
    """Yield ``fn(job)`` for every job in the order of ``jobs`` (in this process when
    workers == 1)."""
    if workers == 1:
        for job in jobs:
            yield fn(job)
        return
    with _pool(workers) as pool:
        yield from pool.map(fn, jobs)
