"""Bounds on the parallelism a user may ask for: worker processes and threads far beyond the
machine's cores buy no speed, and thousands of them are a fork storm or a thread pool that cannot
start (a segfault inside torch), so they are refused with the limit named."""

from __future__ import annotations

import os


def max_parallel() -> int:
    """The most workers or threads one command takes: four per core, at least 8."""
    return max(8, 4 * (os.cpu_count() or 1))


def check_parallel(name: str, value: int, error: type[Exception] = ValueError, zero_ok: bool = False) -> int:
    """``value`` when it is a whole number from 1 (0 where ``zero_ok``: the library's default) to
    :func:`max_parallel`, else ``error`` naming the option, the value and the limit."""
    low = 0 if zero_ok else 1
    limit = max_parallel()
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= limit:
        raise error(f"{name} must be a whole number from {low} to {limit} (four per core of this machine's "
                    f"{os.cpu_count() or 1}), got {value!r}")
    return value


def stop_workers(pool) -> None:
    """Stops a ProcessPoolExecutor now: the work not started is cancelled and the worker processes
    are killed. On an error or a signal a command does not wait for results nobody will read (a
    training can take an hour), and no worker outlives it."""
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.terminate()
    for p in processes:
        p.join(timeout=5)
        if p.is_alive():  # still there (or reaped by the pool's thread meanwhile: then a no-op)
            p.kill()
            p.join(timeout=5)
