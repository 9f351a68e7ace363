"""Ingest a directory of recordings: idempotent, parallel, never stopped by one bad file.

:func:`ingest_directory` finds the recordings under a directory (:func:`find_recordings`),
ingests each one with :func:`fieldkit.ingest.pipeline.ingest_path` on a local executor (the
stage :func:`ingest_on`: each worker writes its run to the store
itself; the catalog serialises the commits), and returns
a :class:`BatchReport` with the counts ok / skipped / failed. Unchanged recordings are
skipped, so running it twice costs one hash per file the second time. Progress is a tqdm
bar on a terminal and one log line per recording (logger ``fieldkit.ingest``) otherwise.

Entries that are not regular files (a FIFO, a device, a socket, a dangling symlink: a
``*.mcap`` symlink to ``/dev/zero`` would be read for ever) are never opened: they are left
out with one line each that names them. Before any work, the store's temporary files left
by killed writers are removed (only those no live writer can own, see
:func:`fieldkit.core.atomic.remove_stale_temps`).
"""

from __future__ import annotations

import contextlib
import logging
import os
import stat
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from fieldkit.core.atomic import TEMP_MARK
from fieldkit.core.errors import FieldkitError, IngestError
from fieldkit.core.executor import Executor, SerialExecutor, executor_from_options
from fieldkit.core.files import file_kind
from fieldkit.core.run import QualityFlag
from fieldkit.ingest.assemble import (
    MANIFEST_SUFFIX,
    RunManifest,
    group_by_stem,
    ingest_manifest,
    load_manifest,
    manifest_digest,
    run_stem,
)
from fieldkit.ingest.pipeline import IngestOptions, IngestReport, ingest_path, source_digest
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.store.runstore import RunStore, worker_store

logger = logging.getLogger("fieldkit.ingest")

RECORDING_SUFFIXES: tuple[str, ...] = (
    ".mcap",
    ".bag",
    ".csv",
    ".mf4",
    ".mdf",
    ".tdms",
    ".blf",
    ".asc",
)
"""File name endings taken for recordings (a ROS 2 bag is a directory holding a
``metadata.yaml``)."""


@dataclass(frozen=True)
class Ignored:
    """An entry named like a recording that is not a regular file, left out unopened."""

    path: Path
    reason: str
    """What it is (``"a FIFO"``, ``"a dangling symlink"``, ...)."""

    def __str__(self) -> str:
        return f"{self.path}: not a regular file ({self.reason}); skipped, never opened"


def _not_regular(path: Path) -> str | None:
    """Why ``path`` (symlinks resolved) is not a regular file, or None when it is one."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return "a dangling symlink" if path.is_symlink() else "vanished"
    except OSError as err:
        return f"cannot stat it: {err.strerror or err}"
    if stat.S_ISREG(mode):
        return None
    return f"a {file_kind(mode)}"


def scan_recordings(directory: Path | str) -> tuple[list[Path], list[Ignored]]:
    """The recordings under ``directory`` (see :func:`find_recordings`) and the entries
    named like recordings that are not regular files (never opened, each logged as a
    warning on logger ``fieldkit.ingest``), both sorted."""
    root = Path(directory)
    if not root.is_dir():
        raise IngestError(f"{root}: not a directory of recordings")
    found: list[Path] = []
    ignored: list[Ignored] = []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        if here != root and "metadata.yaml" in filenames:
            found.append(here)  # a ROS 2 bag
            dirnames[:] = []
            continue
        for f in filenames:
            if f.startswith(".") or not f.lower().endswith(RECORDING_SUFFIXES):
                continue
            why = _not_regular(here / f)
            if why is None:
                found.append(here / f)
            else:
                ignored.append(Ignored(here / f, why))
    ignored.sort(key=lambda i: i.path)
    for item in ignored:
        logger.warning("ingest: %s", item)
    return sorted(found), ignored


def find_recordings(directory: Path | str) -> list[Path]:
    """Recordings under ``directory``, sorted: regular files (symlinks resolved) ending in
    :data:`RECORDING_SUFFIXES` and ROS 2 bag directories (whose inner files are not listed
    again). Hidden files and directories are skipped; so are special files (FIFOs, devices,
    sockets, dangling symlinks), each with a warning on logger ``fieldkit.ingest``."""
    return scan_recordings(directory)[0]


@dataclass
class BatchReport:
    """What happened to every recording of a batch."""

    reports: list[IngestReport] = field(default_factory=list)
    seconds: float = 0.0
    """Wall time of the batch [s]."""
    workers: int = 1
    ignored: list[Ignored] = field(default_factory=list)
    """Entries named like recordings that are not regular files (left out, unopened)."""
    removed_temps: list[Path] = field(default_factory=list)
    """Stale temporary files of killed writers removed from the store before the batch."""
    removed_bytes: int = 0
    """What :attr:`removed_temps` held [bytes]."""

    def _count(self, status: str) -> int:
        return sum(r.status == status for r in self.reports)

    @property
    def n_ok(self) -> int:
        """Recordings ingested now."""
        return self._count("ok")

    @property
    def n_skipped(self) -> int:
        """Recordings already in the store, unchanged."""
        return self._count("skipped")

    @property
    def n_failed(self) -> int:
        """Recordings that could not be ingested (each has a row in the catalog's
        ``failures`` table)."""
        return self._count("failed")

    @property
    def failed(self) -> list[IngestReport]:
        """The reports of the failed recordings."""
        return [r for r in self.reports if r.status == "failed"]

    @property
    def n_values(self) -> int:
        """Raw values decoded in this batch (samples x channels)."""
        return sum(r.n_values for r in self.reports)

    def to_pandas(self) -> pd.DataFrame:
        """One row per recording: source, status, run id, rows, values, seconds, error."""
        return pd.DataFrame(
            [
                {
                    "source": r.source,
                    "status": r.status,
                    "run_id": r.run_id,
                    "usable": r.usable,
                    "n_samples": r.n_samples,
                    "n_values": r.n_values,
                    "seconds": r.seconds,
                    "error": r.error,
                }
                for r in self.reports
            ]
        )

    def __str__(self) -> str:
        rate = self.n_values / self.seconds if self.seconds > 0 else 0.0
        head = (
            f"ingested {len(self.reports)} recordings in {self.seconds:.2f} s "
            f"({self.workers} workers): {self.n_ok} ok, {self.n_skipped} skipped, "
            f"{self.n_failed} failed; {rate / 1e6:.2f} M values/s"
        )
        lines = [head]
        lines += [f"  failed: {r.error}" for r in self.failed]
        lines += [f"  skipped: {item}" for item in self.ignored]
        if self.removed_temps:
            lines.append(
                f"  removed {len(self.removed_temps)} stale temporary files "
                f"({self.removed_bytes / 1e6:.1f} MB) left in the store by interrupted writes"
            )
        return "\n".join(lines)


def remove_stale_temps(store: RunStore) -> tuple[list[Path], int]:
    """Remove the store's stale temporaries; return them and the bytes they held."""
    sizes: dict[Path, int] = {}
    for p in store.runs_dir.rglob(f"{TEMP_MARK}*"):
        with contextlib.suppress(OSError):
            sizes[p] = p.lstat().st_size
    try:
        removed = store.remove_stale_temps()
    except OSError as err:
        logger.warning("ingest: cannot remove stale temporary files in %s: %s", store.root, err)
        return [], 0
    if removed:
        logger.info(
            "ingest: removed %d stale temporary files left in %s by interrupted writes",
            len(removed),
            store.root,
        )
    return removed, sum(sizes.get(p, 0) for p in removed)


def progress_note(bar: Any, done: int, total: int, report: IngestReport) -> None:
    """Show one finished recording: a step of ``bar`` (its status and name beside it), or
    without a bar a log line on logger ``fieldkit.ingest`` (a warning when it failed)."""
    if bar is not None:
        bar.update(1)
        bar.set_postfix_str(f"{report.status} {Path(report.source).name}", refresh=False)
    elif report.status == "failed":
        logger.warning("ingest [%d/%d] %s", done, total, report)
    else:
        logger.info("ingest [%d/%d] %s (%.2f s)", done, total, report, report.seconds)


def ingest_directory(
    directory: Path | str,
    store: RunStore,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    options: IngestOptions | None = None,
    workers: int | None = None,
    progress: bool | None = None,
) -> BatchReport:
    """Ingest every recording under ``directory`` into ``store``.

    Parameters
    ----------
    directory
        Where the recordings are (searched recursively, see :func:`find_recordings`).
    store
        The run store.
    channel_map
        Channel map applied to every recording (foreign recordings), or None.
    options
        Ingest options.
    workers
        Worker processes; None uses every core (at most one per recording), 1 ingests in
        this process (:func:`fieldkit.core.executor.executor_from_options`).
    progress
        Show a progress bar; None shows one when stderr is a terminal (log lines otherwise).

    Returns
    -------
    BatchReport
        Reports in the order of :func:`find_recordings`. ``n_failed`` is what the CLI
        exits with.
    """
    with executor_from_options(workers=workers) as executor:
        return ingest_on(
            executor, directory, store, channel_map, options=options, progress=progress
        )


def skip_report(path: Path, store: RunStore) -> IngestReport | None:
    """The ``skipped`` report of a recording the store holds unchanged, else None."""
    t0 = time.perf_counter()
    try:
        sha = source_digest(path)
    except (OSError, FieldkitError):
        return None  # ingest_path reports it
    row = store.current(sha)
    if row is None:
        return None
    return IngestReport(
        str(path.absolute()),
        "skipped",
        row.run_id,
        n_samples=row.n_samples,
        seconds=time.perf_counter() - t0,
        flags=tuple(QualityFlag(**q) for q in row.quality),
    )


@dataclass(frozen=True)
class IngestItem:
    """One recording (or the files of one run, ``manifest``) to ingest into the store at
    ``store_root``."""

    path: str
    store_root: str
    channel_map: ChannelMap | None = None
    options: IngestOptions | None = None
    manifest: RunManifest | None = None
    """The run of several files; None for one recording (or a manifest file to read)."""

    def __str__(self) -> str:
        return f"recording {self.path}"


def ingest_task(item: IngestItem) -> IngestReport:
    """Ingest one recording (:func:`fieldkit.ingest.ingest_path`; never raises for a bad
    recording, which gets a ``failed`` catalog row instead).

    Idempotent: a re-run after the worker died finds the run in the store (``skipped``)
    or, if the first attempt was killed before its catalog commit, writes it again over the
    same path.
    """

    if item.manifest is not None or item.path.endswith(MANIFEST_SUFFIX):
        return ingest_manifest(
            item.manifest or Path(item.path), worker_store(item.store_root), options=item.options
        )
    return ingest_path(
        item.path, worker_store(item.store_root), item.channel_map, options=item.options
    )


def scan_manifests(directory: Path | str) -> list[Path]:
    """Run manifests (``*.run.toml``, regular files) under ``directory``, sorted; hidden
    files and directories are skipped."""
    found: list[Path] = []
    for dirpath, dirnames, filenames in os.walk(directory):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith(".") and f.endswith(MANIFEST_SUFFIX):
                p = Path(dirpath) / f
                if _not_regular(p) is None:
                    found.append(p)
    return sorted(found)


def plan_runs(
    paths: Sequence[Path], manifests: Sequence[Path], channel_map: ChannelMap | None = None
) -> list[Path | RunManifest]:
    """What a batch ingests, sorted by path: each manifest (parsed, or its path when it
    cannot be parsed, which then fails with its error), the runs grouped by stem
    (:func:`fieldkit.ingest.assemble.group_by_stem`, whose CAN logs take ``channel_map``), and
    every other recording alone. A file a manifest names is not ingested alone; a manifest
    that cannot be parsed keeps the files of its stem from being ingested alone too."""
    units: list[Path | RunManifest] = []
    claimed: set[Path] = set()
    for mp in manifests:
        try:
            m = load_manifest(mp)
        except FieldkitError:
            units.append(mp)
            claimed.update(p for p in paths if p.parent == mp.parent
                           and run_stem(p) == run_stem(mp))  # fmt: skip
            continue
        units.append(m)
        claimed.update(f.path.absolute() for f in m.files)
    rest = [p for p in paths if p.absolute() not in claimed and p not in claimed]
    grouped, alone = group_by_stem(rest)
    if channel_map is not None:  # the batch's map decodes the CAN logs of grouped runs
        grouped = [
            replace(
                g,
                files=tuple(
                    replace(f, channel_map=channel_map) if f.role == "can" else f for f in g.files
                ),
            )
            for g in grouped
        ]
    units.extend(grouped)
    units.extend(alone)
    return sorted(units, key=_unit_path)


def _first_given(unit: Path | RunManifest, given: Sequence[Path]) -> int:
    """Where the first of a unit's files (or its manifest) stands in ``given``."""
    members = (
        [unit.path, *(f.path for f in unit.files)] if isinstance(unit, RunManifest) else [unit]
    )
    at = {p.absolute(): i for i, p in enumerate(given)}
    return min((at[m.absolute()] for m in members if m.absolute() in at), default=len(given))


def _unit_path(unit: Path | RunManifest) -> Path:
    return unit.path if isinstance(unit, RunManifest) else unit


def _skip_unit(unit: Path | RunManifest, store: RunStore) -> IngestReport | None:
    if not isinstance(unit, RunManifest):
        return None if unit.name.endswith(MANIFEST_SUFFIX) else skip_report(unit, store)
    t0 = time.perf_counter()
    try:
        sha = manifest_digest(unit)
    except (OSError, FieldkitError):
        return None
    row = store.current(sha)
    if row is None:
        return None
    return IngestReport(
        str(unit.path.absolute()),
        "skipped",
        row.run_id,
        n_samples=row.n_samples,
        seconds=time.perf_counter() - t0,
        flags=tuple(QualityFlag(**q) for q in row.quality),
    )


def ingest_on(
    executor: Executor | None,
    recordings: str | Path | Sequence[str | Path],
    store: RunStore,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    options: IngestOptions | None = None,
    progress: bool | None = None,
) -> BatchReport:
    """Ingest recordings into ``store``, one task per recording on ``executor``; one bad
    recording never stops the batch.

    Unchanged recordings are skipped here, by hash, before any task starts; a recording
    whose worker died on every attempt is reported ``failed`` (with a catalog row).

    Parameters
    ----------
    executor
        Where the recordings are ingested (None: this process). A single recording to
        ingest runs in this process when the executor is a local pool
        (:meth:`~fieldkit.core.executor.Executor.for_tasks`).
    recordings
        A directory (searched as by :func:`fieldkit.ingest.find_recordings`) or the
        recordings themselves.
    store
        The run store (its path must be reachable from the workers).
    channel_map
        Channel map for foreign recordings (parsed here once, errors before any work), or
        None.
    options
        Ingest options.
    progress
        Show a progress bar; None shows one when stderr is a terminal (log lines on logger
        ``fieldkit.ingest`` otherwise).

    Returns
    -------
    BatchReport
        Reports in the order of the recordings (sorted, for a directory). ``n_failed`` is
        what the CLI exits with.
    """
    from fieldkit.core.progress import progress_bar
    from fieldkit.recording.channelmap import ChannelMap

    opt = options or IngestOptions()
    if isinstance(channel_map, str | Path):
        channel_map = ChannelMap.load(channel_map)
    ignored: list[Ignored] = []
    if isinstance(recordings, str | Path):
        found, ignored = scan_recordings(recordings)
        units = plan_runs(found, scan_manifests(recordings), channel_map)
    else:
        given = [Path(p) for p in recordings]
        units = plan_runs(
            [p for p in given if not p.name.endswith(MANIFEST_SUFFIX)],
            [p for p in given if p.name.endswith(MANIFEST_SUFFIX)],
            channel_map,
        )
        units.sort(key=lambda u: _first_given(u, given))  # reports in the order given
    paths = [_unit_path(u) for u in units]
    runs = {_unit_path(u): u for u in units if isinstance(u, RunManifest)}
    # The catalog is read and written here through a store opened in this thread: an SQLite
    # connection belongs to the thread that opened it, and ``store`` may be another's.
    here = RunStore(store.root)
    base = executor or SerialExecutor()
    removed, removed_bytes = remove_stale_temps(here)
    t0 = time.perf_counter()
    root = str(store.root.absolute())
    done: dict[Path, IngestReport] = {}
    bar = progress_bar(len(paths), "ingest", unit="run", enabled=progress)
    try:
        todo: list[Path] = []
        # Only a store that holds runs can skip a recording (and only then is each hashed).
        may_skip = not opt.force and bool(here.catalog.rows(status="ok"))
        for p in paths:
            report = _skip_unit(runs.get(p, p), here) if may_skip else None
            if report is None:
                todo.append(p)
            else:
                done[p] = report
                progress_note(bar, len(done), len(paths), report)

        def finished(i: int, report: IngestReport) -> None:
            done[todo[i]] = report
            progress_note(bar, len(done), len(paths), report)

        def died(i: int, why: str) -> IngestReport:
            path = todo[i].absolute()
            message = f"{path}: ingest: {why}"
            here.record_failure(path, message)
            return IngestReport(str(path), "failed", error=message)

        ex = base.for_tasks(len(todo))
        items = [IngestItem(str(p.absolute()), root, channel_map, opt, runs.get(p)) for p in todo]
        ex.map(ingest_task, items, on_result=finished, on_died=died)
    finally:
        if bar is not None:
            bar.close()
    # workers of a shared executor keep their connections open: the file alone must hold
    # the catalog for what reads it next (a report's provenance hashes it)
    here.catalog.checkpoint()
    here.catalog.close()
    return BatchReport(
        [done[p] for p in paths],
        time.perf_counter() - t0,
        base.workers_for(len(todo)),
        ignored,
        removed,
        removed_bytes,
    )
