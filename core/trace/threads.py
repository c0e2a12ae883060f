"""Spreading independent chunks of work over threads (numpy releases the GIL in its kernels)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

CACHE_RAYS = 1 << 15  # rays per step of a loop whose temporaries should stay in the CPU cache


def default_workers() -> int:
    """The machine's core count (the CPUs this process may run on)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not on Linux
        return max(1, os.cpu_count() or 1)


def run_chunks(fn, chunks, workers=None) -> None:
    """Call ``fn(chunk)`` for every chunk, on up to ``workers`` threads (None: all cores).

    Each call must write only its own part of the output, so the result does not depend on the
    number of workers. Exceptions propagate.
    """
    chunks = list(chunks)
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise ValueError(f"workers must be >= 1; got {workers}")
    if workers == 1 or len(chunks) <= 1:
        for chunk in chunks:
            fn(chunk)
        return
    with ThreadPoolExecutor(max_workers=min(workers, len(chunks))) as pool:
        for future in [pool.submit(fn, chunk) for chunk in chunks]:
            future.result()


def ray_chunks(n: int, size: int) -> list[slice]:
    """Slices covering range(n) in pieces of at most ``size``."""
    size = max(1, int(size))
    return [slice(s, min(s + size, n)) for s in range(0, n, size)]
