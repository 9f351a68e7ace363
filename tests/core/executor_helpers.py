"""Tasks and fixtures' helpers for the executor tests (importable by pool workers)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from fieldkit.core.errors import AnalysisError


def square_after(item: tuple[int, float]) -> int:
    """``n * n`` after sleeping ``delay`` [s] (later items may finish first)."""
    n, delay = item
    time.sleep(delay)
    return n * n


def fail_on_three(n: int) -> int:
    """Raises a fieldkit error for 3 and a ZeroDivisionError for 0."""
    if n == 3:
        raise AnalysisError(f"run {n}: no such channel")
    return 10 // n


def die_once(item: tuple[str, int]) -> int:
    """Kill this worker process the first time (marker file absent), then return ``n``."""
    marker, n = item
    if n == 1 and not Path(marker).exists():
        Path(marker).write_text("died once\n", encoding="utf-8")
        os._exit(13)
    return n


def die_on_one(item: tuple[str, int]) -> int:
    """Kill this worker process for ``n == 1``, every time; return ``n`` otherwise."""
    _, n = item
    if n == 1:
        os._exit(13)
    return n


def always_die(n: int) -> int:
    """Kill this worker process, every time."""
    os._exit(13)


def thread_env(name: str) -> str | None:
    """The worker's value of an environment variable."""
    return os.environ.get(name)


def blas_threads(_: object) -> list[tuple[str, int]]:
    """(library file name, threads) of every BLAS/OpenMP pool loaded in this worker, after
    numpy and scipy.linalg are loaded (what a task's linear algebra runs with)."""
    import numpy  # noqa: F401, ICN001
    import scipy.linalg  # noqa: F401
    from threadpoolctl import threadpool_info

    return sorted((Path(i["filepath"]).name, int(i["num_threads"])) for i in threadpool_info())
