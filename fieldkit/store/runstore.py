"""The run store: one Parquet file per run in Hive-style partitions, plus the catalog.

``STORE/catalog.sqlite`` (:mod:`fieldkit.store.catalog`) and
``STORE/runs/campaign=<c>/controller=<k>/run=<id>/part-0.parquet``, partition values
percent-encoded; each file carries its units, run metadata, quality flags and the fieldkit
version in its Arrow schema. A write goes Parquet to a hidden temporary, ``fsync``, rename
inside the catalog's transaction, commit, so every ``ok`` row has its complete file at
every instant (:meth:`RunStore.verify`) and ``put`` is safe from many processes and on
retry. Names are checked by :func:`validate_run_name`. Layout and consistency rules:
``docs/ingest.md``.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any
from urllib.parse import quote

import pyarrow as pa
import pyarrow.parquet as pq

from fieldkit._version import __version__
from fieldkit.core.atomic import TEMP_MARK, publish, remove_stale_temps, write_temp
from fieldkit.core.errors import StoreError
from fieldkit.core.run import QualityFlag, Run, RunMeta
from fieldkit.core.schema import INT64_MAX
from fieldkit.store.catalog import Catalog, CatalogRow, Failure, Problem

PART_NAME = "part-0.parquet"
"""File name of a run's table inside its partition directory."""

PARQUET_COMPRESSION = "zstd"
"""Parquet codec (read by pyarrow, Spark >= 3.2, DuckDB, Dask)."""

META_KEY = b"fieldkit.meta"
UNITS_KEY = b"fieldkit.units"
QUALITY_KEY = b"fieldkit.quality"
VERSION_KEY = b"fieldkit.version"
_PUT_ATTEMPTS = 5

MAX_NAME_CHARS = 128
"""Longest run id, campaign or controller name [characters]: its partition directory name
stays within the 255 bytes of common file systems."""
NAME_CHARACTERS = "letters A-Z a-z, digits, space and _ . - + @ ~ , = (parts joined by /)"
"""The characters a run id, campaign or controller may hold, in words."""
_NAME_CHAR = re.compile(r"[A-Za-z0-9 _.+@~,=/-]")


def validate_run_name(kind: str, value: object) -> str:
    """Return ``value`` when it is a valid run id, campaign or controller name.

    ``kind`` names what is checked in the message (``"run id"``, ``"campaign"``, ...).

    Raises
    ------
    StoreError
        Not a string, empty, too long, a character outside :data:`NAME_CHARACTERS`, or an
        empty, ``.``/``..`` or space-padded part.
    """

    def bad(why: str) -> StoreError:
        return StoreError(
            f"{kind} {value!r} is not valid: {why} (allowed: 1-{MAX_NAME_CHARS} characters "
            f"of {NAME_CHARACTERS})"
        )

    if not isinstance(value, str):
        raise bad(f"a {type(value).__name__}, not a string")
    if not value:
        raise bad("empty")
    if len(value) > MAX_NAME_CHARS:
        raise bad(f"{len(value)} characters")
    for ch in value:
        if not _NAME_CHAR.fullmatch(ch):
            raise bad(f"character {ch!r} is not allowed")
    for part in value.split("/"):
        if part in ("", ".", ".."):
            raise bad(f"part {part!r} between slashes")
        if part != part.strip(" "):
            raise bad(f"part {part!r} starts or ends with a space")
    return value


def _segment(name: str, value: str) -> str:
    return f"{name}={quote(value, safe='')}"


def _flags_to_json(flags: Iterable[QualityFlag]) -> str:
    return json.dumps(
        [
            {"code": q.code, "channel": q.channel, "message": q.message, "severity": q.severity}
            for q in flags
        ]
    )


def _flags_from_json(text: str) -> list[QualityFlag]:
    return [QualityFlag(**item) for item in json.loads(text)]


def run_to_arrow(run: Run) -> pa.Table:
    """The Arrow table stored for a run: columns with units, metadata in the schema."""
    table = pa.Table.from_pandas(run.data, preserve_index=False)
    fields = [f.with_metadata({b"unit": run.units.get(f.name, "").encode()}) for f in table.schema]
    metadata = {
        META_KEY: json.dumps(run.meta.to_dict()).encode(),
        UNITS_KEY: json.dumps(dict(run.units)).encode(),
        QUALITY_KEY: _flags_to_json(run.quality).encode(),
        VERSION_KEY: __version__.encode(),
    }
    return table.cast(pa.schema(fields, metadata=metadata))


def run_from_arrow(table: pa.Table, where: str) -> Run:
    """Inverse of :func:`run_to_arrow`; ``where`` names the file in error messages."""
    md = table.schema.metadata or {}
    try:
        meta = RunMeta.from_dict(json.loads(md[META_KEY]))
        units = dict(json.loads(md[UNITS_KEY]))
        quality = _flags_from_json(md[QUALITY_KEY].decode())
    except (KeyError, ValueError, TypeError) as err:
        raise StoreError(
            f"{where}: not a fieldkit run table (schema metadata missing or corrupt: {err}); "
            "re-ingest its source"
        ) from err
    data = table.replace_schema_metadata(None).to_pandas()
    return Run(meta=meta, data=data, units=units, quality=quality)


@dataclass
class StoreCheck:
    """Result of :meth:`RunStore.verify`: what, if anything, is inconsistent."""

    missing: list[str] = field(default_factory=list)
    """Run ids whose ``ok`` row has no Parquet file."""
    mismatched: list[str] = field(default_factory=list)
    """Run ids whose file was written from other source bytes than the row says."""
    unreadable: list[str] = field(default_factory=list)
    """Visible Parquet files that cannot be read (a partial write would land here)."""
    orphans: list[str] = field(default_factory=list)
    """Complete Parquet files with no ``ok`` row (left by a kill before the commit)."""
    temps: list[str] = field(default_factory=list)
    """Hidden temporary files left by a killed writer."""

    @property
    def consistent(self) -> bool:
        """No catalog row points at a missing, foreign or broken file."""
        return not (self.missing or self.mismatched or self.unreadable)

    @property
    def complete(self) -> bool:
        """Consistent, and nothing left over (no orphans, no temporary files)."""
        return self.consistent and not (self.orphans or self.temps)

    def __str__(self) -> str:
        parts = [
            f"{name}: {', '.join(items)}"
            for name, items in (
                ("missing", self.missing),
                ("mismatched", self.mismatched),
                ("unreadable", self.unreadable),
                ("orphans", self.orphans),
                ("temps", self.temps),
            )
            if items
        ]
        return "store consistent and complete" if not parts else "; ".join(parts)


class RunStore:
    """Runs as partitioned Parquet plus an SQLite catalog.

    Parameters
    ----------
    path
        Store root; created if missing.

    Examples
    --------
    >>> store = RunStore(tmp_path / "store")          # doctest: +SKIP
    >>> store.put(run)                                # doctest: +SKIP
    >>> [m.run_id for m in store.runs(controller="passive", usable_only=True)]  # doctest: +SKIP
    """

    def __init__(self, path: Path | str) -> None:
        self.root = Path(path)
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"store {self.root}: exists and is not a directory")
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.catalog = Catalog(self.root / "catalog.sqlite")
        """The store's :class:`~fieldkit.store.catalog.Catalog`."""

    def __repr__(self) -> str:
        return f"RunStore({str(self.root)!r})"

    @property
    def runs_dir(self) -> Path:
        """Root of the Hive partitions."""
        return self.root / "runs"

    def path_for(self, meta: RunMeta) -> Path:
        """Where the Parquet file of a run lives."""
        return (
            self.runs_dir
            / _segment("campaign", meta.campaign)
            / _segment("controller", meta.controller)
            / _segment("run", meta.run_id)
            / PART_NAME
        )

    # --- writes ----------------------------------------------------------------------
    def put(
        self,
        run: Run,
        *,
        source_size: int | None = None,
        source_mtime_ns: int | None = None,
        extra_problems: Iterable[QualityFlag] = (),
    ) -> CatalogRow:
        """Store a run atomically: its Parquet file first, then its catalog row.

        Parameters
        ----------
        run
            The calibrated run. ``run.meta.source_file`` and ``source_sha256`` identify
            where it came from.
        source_size, source_mtime_ns
            Size [bytes] and modification time [ns] of the source file; read from the file
            when omitted and the file exists.
        extra_problems
            Findings to list in the ``problems`` table besides ``run.quality`` (e.g.
            the reader's notes).

        Raises
        ------
        StoreError
            A name is not valid (:func:`validate_run_name`), the run id is already held
            from another source file that still exists, or the write failed.
        """
        meta = run.meta
        validate_run_name("run id", meta.run_id)
        validate_run_name("campaign", meta.campaign)
        validate_run_name("controller", meta.controller)
        if not -INT64_MAX <= meta.run_index <= INT64_MAX:
            raise StoreError(
                f"run {meta.run_id!r}: run index {meta.run_index} does not fit the catalog's "
                "64-bit integers; give the recording a smaller run_index"
            )
        if (source_size is None or source_mtime_ns is None) and meta.source_file:
            try:
                st = os.stat(meta.source_file)
            except OSError:
                pass
            else:
                source_size = st.st_size if source_size is None else source_size
                source_mtime_ns = st.st_mtime_ns if source_mtime_ns is None else source_mtime_ns
        final = self.path_for(meta)
        table = run_to_arrow(run)
        row = CatalogRow(
            run_id=meta.run_id,
            campaign=meta.campaign,
            controller=meta.controller,
            run_index=meta.run_index,
            source_file=meta.source_file,
            source_sha256=meta.source_sha256,
            source_size=source_size,
            source_mtime_ns=source_mtime_ns,
            fieldkit_version=__version__,
            ingested_at=datetime.now(UTC).isoformat(timespec="seconds"),
            meta_json=json.dumps(meta.to_dict()),
            quality_json=_flags_to_json(run.quality),
            status="ok",
            data_path=final.relative_to(self.root).as_posix(),
            n_samples=len(run.data),
            usable=run.usable,
        )
        problems = [
            Problem(meta.run_id, q.channel, q.code, q.message, q.severity)
            for q in (*run.quality, *extra_problems)
        ]

        def write(tmp: Path) -> None:
            # no dictionary pages: measured float signals never repeat, and trying costs
            # 2.5x the write time for a larger file
            pq.write_table(table, tmp, compression=PARQUET_COMPRESSION, use_dictionary=False)

        try:
            tmp = write_temp(final, write)
        except OSError as err:
            raise StoreError(f"store {self.root}: cannot write {final} ({err})") from err
        try:
            old_paths: set[str] = set()
            for _ in range(_PUT_ATTEMPTS):
                existing = self.catalog.row(meta.run_id)
                if existing is not None and _keeps(existing, meta):
                    return existing  # the temporary goes in ``finally``
                if existing is not None:
                    self._refuse_conflict(existing, meta)
                    old_paths.add(existing.data_path)
                    # Replacing a run: its row goes first (own transaction), so that a kill
                    # before the new commit leaves an orphan file, never a row that
                    # describes other bytes.
                    self.catalog.delete(meta.run_id)
                if self.catalog.insert_new(row, problems, lambda: publish(tmp, final)):
                    break
            else:  # pragma: no cover - needs a writer re-inserting the run id every time
                raise StoreError(
                    f"store {self.root}: run {meta.run_id!r} is being written by other "
                    f"processes; {_PUT_ATTEMPTS} attempts failed"
                )
        except OSError as err:
            raise StoreError(f"store {self.root}: cannot move {final} into place ({err})") from err
        finally:
            tmp.unlink(missing_ok=True)
        for old in old_paths - {row.data_path, ""}:
            # A run whose campaign or controller changes moves partition: its file in the
            # previous partition is an orphan, removed after the commit (the store stays
            # consistent).
            (self.root / old).unlink(missing_ok=True)
        return row

    def _refuse_conflict(self, existing: CatalogRow, meta: RunMeta) -> None:
        if (
            existing.status == "ok"
            and existing.source_file != meta.source_file
            and existing.source_sha256 != meta.source_sha256
            and Path(existing.source_file).exists()
        ):
            raise StoreError(
                f"run id {meta.run_id!r} from {meta.source_file} is already in the store "
                f"from another recording, {existing.source_file}; give one of them another "
                "run index or campaign"
            )

    def record_failure(
        self,
        source: Path | str,
        error: BaseException | str,
        *,
        source_sha256: str = "",
        channel: str = "",
        code: str = "ingest_failed",
    ) -> Failure:
        """Record in the catalog that a recording could not be ingested.

        The failure goes to the catalog's ``failures`` table, keyed by the source file
        (replacing any failure already recorded for that file), with ``channel`` (the topic
        at fault, if known) and ``code``. A later successful ingest of the same file
        removes it. Runs are never touched, whatever their ids.
        """
        src = str(source)
        try:
            st = os.stat(src)
            size, mtime = st.st_size, st.st_mtime_ns
        except OSError:
            size, mtime = None, None
        message = str(error) if str(error) else type(error).__name__
        failure = Failure(
            source_file=src,
            source_sha256=source_sha256,
            source_size=size,
            source_mtime_ns=mtime,
            fieldkit_version=__version__,
            ingested_at=datetime.now(UTC).isoformat(timespec="seconds"),
            channel=channel,
            code=code,
            error=message,
        )
        self.catalog.record_failure(failure)
        return failure

    # --- reads -----------------------------------------------------------------------
    def current(self, source_sha256: str) -> CatalogRow | None:
        """The ``ok`` row ingested from these source bytes by this fieldkit version.

        Ingest skips a file for which this returns a row.
        """
        for row in self.catalog.rows(status="ok", source_sha256=source_sha256):
            if row.fieldkit_version == __version__ and (self.root / row.data_path).exists():
                return row
        return None

    def get(self, run_id: str) -> Run:
        """Load a run by id.

        Raises
        ------
        StoreError
            No such run (the message lists a few that exist), or its file is missing or
            does not match the catalog.
        """
        row = self.catalog.row(run_id)
        if row is None or row.status != "ok":
            held = [r.run_id for r in self.catalog.rows(status="ok")]
            shown = ", ".join(held[:10]) + (" ..." if len(held) > 10 else "")
            raise StoreError(
                f"store {self.root}: run {run_id!r} is not in the store; runs held: "
                f"{shown or 'none'}"
            )
        path = self.root / row.data_path
        try:
            table = pq.ParquetFile(path).read()
        except (OSError, pa.ArrowException) as err:
            raise StoreError(
                f"store {self.root}: run {run_id!r}: cannot read {path} ({err}); "
                "re-run ingest to restore it"
            ) from err
        run = run_from_arrow(table, str(path))
        if run.meta.source_sha256 != row.source_sha256:
            raise StoreError(
                f"store {self.root}: run {run_id!r}: {path} was written from other source "
                "bytes than the catalog records (an interrupted re-ingest); re-run ingest"
            )
        return run

    def runs(
        self,
        campaign: str | None = None,
        controller: str | None = None,
        usable_only: bool = False,
    ) -> list[RunMeta]:
        """Metadata of the stored runs, ordered by campaign, controller and run index.

        Parameters
        ----------
        campaign, controller
            Keep only runs of this campaign / controller.
        usable_only
            Drop runs with an ``error``-severity quality flag.
        """
        rows = self.catalog.rows(status="ok", campaign=campaign, controller=controller)
        return [RunMeta.from_dict(r.meta) for r in rows if r.usable or not usable_only]

    def failures(self) -> list[Failure]:
        """The recordings that could not be ingested, ordered by source file."""
        return self.catalog.failures()

    def dataset(self) -> Any:
        """All runs as one ``pyarrow.dataset.Dataset`` with Hive partition columns
        ``campaign``, ``controller`` and ``run`` (the run id)."""
        import pyarrow.dataset as ds

        return ds.dataset(self.runs_dir, format="parquet", partitioning="hive")

    # --- maintenance -----------------------------------------------------------------
    def remove_stale_temps(self) -> list[Path]:
        """Delete the temporary files killed writers left; safe while others write
        (:func:`fieldkit.core.atomic.remove_stale_temps`)."""
        return remove_stale_temps(self.runs_dir)

    def verify(self) -> StoreCheck:
        """Check the store's consistency (the rules: ``docs/ingest.md``)."""
        check = StoreCheck()
        known: dict[str, CatalogRow] = {}
        for row in self.catalog.rows(status="ok"):
            path = self.root / row.data_path
            known[path.resolve().as_posix()] = row
            if not path.exists():
                check.missing.append(row.run_id)
        for path in sorted(self.runs_dir.rglob("*")):
            if not path.is_file():
                continue
            rel = path.relative_to(self.root).as_posix()
            if path.name.startswith(TEMP_MARK):
                check.temps.append(rel)
                continue
            try:
                md = pq.read_schema(path).metadata or {}
                sha = json.loads(md[META_KEY]).get("source_sha256", "")
            except (OSError, pa.ArrowException, KeyError, ValueError) as err:
                check.unreadable.append(f"{rel} ({err})")
                continue
            found = known.get(path.resolve().as_posix())
            if found is None:
                check.orphans.append(rel)
            elif sha != found.source_sha256:
                check.mismatched.append(found.run_id)
        return check


_STORES: dict[str, RunStore] = {}


def worker_store(root: str | Path) -> RunStore:
    """The :class:`RunStore` at ``root``, opened once per worker process."""
    key = str(root)
    store = _STORES.get(key)
    if store is None:
        store = _STORES[key] = RunStore(key)
    return store


def runs_from_store(store: RunStore, campaign: str | None = None) -> list[Run]:
    """Every stored run of ``campaign`` (usable or not: selection reports the unusable)."""
    return [store.get(m.run_id) for m in store.runs(campaign=campaign)]


def _keeps(existing: CatalogRow, meta: RunMeta) -> bool:
    """Whether the stored row stands for a run of the same bytes from a copy whose path
    sorts first: two copies of one recording in a batch then store the same run whichever
    worker finishes last (the first path, as a serial batch does by skipping the second)."""
    return (
        existing.status == "ok"
        and existing.fieldkit_version == __version__
        and bool(meta.source_sha256)
        and existing.source_sha256 == meta.source_sha256
        and existing.source_file < meta.source_file
        and Path(existing.source_file).exists()
    )
