"""The thread pool that runs a batch's chunks through the ``nogil`` kernels."""

from __future__ import annotations

import concurrent.futures
import os
import threading

__all__ = ["run_chunked", "set_num_threads", "get_num_threads"]

_POOL = None
_POOL_THREADS = 0
_POOL_LOCK = threading.Lock()


def _default_threads() -> int:
    value = os.environ.get("HOMATT_NUM_THREADS", "")
    if value.isdigit() and int(value) > 0:
        return int(value)
    return os.cpu_count() or 1


_THREADS = [_default_threads()]


def set_num_threads(n: int) -> None:
    """Threads used for batches (1: everything on the calling thread)."""
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"the number of threads must be an integer >= 1, got {n!r}")
    _THREADS[0] = n


def get_num_threads() -> int:
    """Threads of homatt's batch pool (``HOMATT_NUM_THREADS``, or :func:`set_num_threads`)."""
    return _THREADS[0]


def _pool(threads: int):
    global _POOL, _POOL_THREADS
    with _POOL_LOCK:
        if _POOL is None or _POOL_THREADS != threads:
            if _POOL is not None:
                _POOL.shutdown(wait=False)
            _POOL = concurrent.futures.ThreadPoolExecutor(threads, thread_name_prefix="homatt")
            _POOL_THREADS = threads
        return _POOL


def run_chunked(run, count: int, chunk: int, threads: int | None = None, done=None) -> None:
    """Call ``run(start, stop)`` over ``[0, count)`` in chunks of ``chunk``.

    With more than one chunk and more than one thread the chunks go to the thread pool, which
    hands them out one at a time (a thread slowed by a busy neighbour simply takes fewer).
    ``done(stop - start)`` is called after each chunk, on the calling thread.
    """
    threads = get_num_threads() if threads is None else threads
    bounds = [(a, min(a + chunk, count)) for a in range(0, count, chunk)]
    if threads <= 1 or len(bounds) <= 1:
        for a, b in bounds:
            run(a, b)
            if done is not None:
                done(b - a)
        return
    pool = _pool(threads)
    futures = {pool.submit(run, a, b): b - a for a, b in bounds}
    try:
        for future in concurrent.futures.as_completed(futures):
            future.result()
            if done is not None:
                done(futures[future])
    except BaseException:
        for future in futures:
            future.cancel()
        raise
