"""Ingest's per-recording task on any :class:`~fieldkit.core.executor.Executor`: one
recording into the store, idempotent, so a task whose worker died can be re-run."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from fieldkit.core.executor import Executor, map_runs
from fieldkit.store.runstore import worker_store

if TYPE_CHECKING:
    from fieldkit.ingest.batch import BatchReport
    from fieldkit.ingest.pipeline import IngestOptions, IngestReport
    from fieldkit.recording.channelmap import ChannelMap
    from fieldkit.store.runstore import RunStore


@dataclass(frozen=True)
class IngestItem:
    """One recording to ingest into the store at ``store_root``."""

    path: str
    store_root: str
    channel_map: ChannelMap | None = None
    options: IngestOptions | None = None

    def __str__(self) -> str:
        return f"recording {self.path}"


def ingest_task(item: IngestItem) -> IngestReport:
    """Ingest one recording (:func:`fieldkit.ingest.ingest_path`; never raises for a bad
    recording, which gets a ``failed`` catalog row instead).

    Idempotent: a re-run after the worker died finds the run in the store (``skipped``)
    or, if the first attempt was killed before its catalog commit, writes it again over the
    same path.
    """
    from fieldkit.ingest.pipeline import ingest_path

    return ingest_path(
        item.path, worker_store(item.store_root), item.channel_map, options=item.options
    )


def ingest_on(
    executor: Executor | None,
    recordings: str | Path | Sequence[str | Path],
    store: RunStore,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    options: IngestOptions | None = None,
) -> BatchReport:
    """Ingest recordings into ``store`` with one task per recording on ``executor``
    (``fieldkit ingest --cluster/--scheduler``).

    Parameters
    ----------
    executor
        Where the recordings are ingested (None: this process).
    recordings
        A directory (searched as by :func:`fieldkit.ingest.find_recordings`) or the
        recordings themselves.
    store
        The run store (its path must be reachable from the workers).
    channel_map
        Channel map for foreign recordings (parsed here once), or None.
    options
        Ingest options.

    Returns
    -------
    BatchReport
        Reports in the order of the recordings (sorted, for a directory).
    """
    from fieldkit.ingest.batch import BatchReport, Ignored, remove_stale_temps, scan_recordings
    from fieldkit.recording.channelmap import ChannelMap

    t0 = time.perf_counter()
    ignored: list[Ignored] = []
    if isinstance(recordings, str | Path):
        paths, ignored = scan_recordings(recordings)
    else:
        paths = [Path(p) for p in recordings]
    if isinstance(channel_map, str | Path):
        channel_map = ChannelMap.load(channel_map)
    removed, removed_bytes = remove_stale_temps(store)
    root = str(store.root.absolute())
    items = [IngestItem(str(Path(p).absolute()), root, channel_map, options) for p in paths]
    reports = map_runs(executor, ingest_task, items)
    workers = executor.workers if executor is not None else 1
    return BatchReport(
        list(reports), time.perf_counter() - t0, workers, ignored, removed, removed_bytes
    )
