"""Progress bars of long CLI work (ingest, campaign simulation, report), one mechanism.

A bar is a ``tqdm`` bar on stderr, shown only when stderr is a terminal (or when asked
for): piped or logged output stays free of bar redraws, and stdout keeps only results.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any


def progress_bar(
    total: int, desc: str, *, unit: str = "run", enabled: bool | None = None
) -> Any | None:
    """A tqdm bar of ``total`` steps on stderr, or None when it is not shown.

    Parameters
    ----------
    total
        Steps of the work (runs, recordings, report stages).
    desc
        The bar's label (the command's stage: ``"ingest"``, ``"simulate"``, ``"report"``).
    unit
        What one step is.
    enabled
        True: always shown; False: never; None: shown when stderr is a terminal.
    """
    if enabled is None:
        enabled = sys.stderr.isatty()
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr)


@contextmanager
def run_progress(
    labels: Sequence[str], desc: str, *, unit: str = "run", enabled: bool | None = None
) -> Iterator[Callable[[int], None] | None]:
    """A bar over the items ``labels`` name, as the ``on_done`` hook of
    :func:`fieldkit.core.executor.map_runs` (item ``i`` finished: one step, its label shown), or
    None when no bar is shown; the bar is closed when the block ends."""
    bar = progress_bar(len(labels), desc, unit=unit, enabled=enabled)
    if bar is None:
        yield None
        return

    def done(i: int) -> None:
        bar.set_postfix_str(str(labels[i]), refresh=False)
        bar.update(1)

    try:
        yield done
    finally:
        bar.close()


@contextmanager
def stage_progress(
    stages: Sequence[str], desc: str, *, enabled: bool | None = None
) -> Iterator[Callable[[str], None]]:
    """A bar over named stages: each call ``step(name)`` completes the stage before it and
    shows ``name`` as the one running; the last stage completes when the block ends.
    Without a bar ``step`` does nothing."""
    bar = progress_bar(len(stages), desc, unit="step", enabled=enabled)
    started = [False]

    def step(name: str) -> None:
        if bar is None:
            return
        if started[0]:
            bar.update(1)
        started[0] = True
        bar.set_postfix_str(name)

    try:
        yield step
        if bar is not None and started[0]:
            bar.update(1)
    finally:
        if bar is not None:
            bar.close()
