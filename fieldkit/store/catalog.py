"""The run store's catalog: one SQLite file beside the Parquet partitions.

Tables ``runs`` (one ``ok`` row per run: source, SHA-256, version, metadata, flags, Parquet
path), ``problems`` (findings per run) and ``failures`` (recordings that could not be
ingested, keyed by source file). A run exists when its ``ok`` row exists; every change of a
run is one transaction committed after its Parquet file is in place. WAL mode with
``synchronous=FULL``; writers wait up to :data:`BUSY_TIMEOUT_S` for the lock. The tables'
columns and the schema versions (:data:`SCHEMA_VERSION`): ``docs/ingest.md``.
"""

from __future__ import annotations

import json
import os
import sqlite3
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from fieldkit.core.errors import StoreError

BUSY_TIMEOUT_S = 60.0
"""How long a writer waits for another process's write transaction [s]."""

SCHEMA_VERSION = 2
"""Catalog schema version, kept in SQLite's ``user_version``."""

_SCHEMA = """
CREATE TABLE IF NOT EXISTS runs (
    run_id            TEXT PRIMARY KEY,
    campaign          TEXT,
    controller        TEXT,
    run_index         INTEGER,
    source_file       TEXT NOT NULL,
    source_sha256     TEXT NOT NULL,
    source_size       INTEGER,
    source_mtime_ns   INTEGER,
    fieldkit_version  TEXT NOT NULL,
    ingested_at       TEXT NOT NULL,
    meta_json         TEXT NOT NULL,
    quality_json      TEXT NOT NULL,
    status            TEXT NOT NULL CHECK (status IN ('ok', 'failed')),
    error             TEXT NOT NULL DEFAULT '',
    data_path         TEXT NOT NULL DEFAULT '',
    n_samples         INTEGER NOT NULL DEFAULT 0,
    usable            INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX IF NOT EXISTS runs_source ON runs (source_file);
CREATE INDEX IF NOT EXISTS runs_sha ON runs (source_sha256);
CREATE INDEX IF NOT EXISTS runs_group ON runs (campaign, controller, run_index);
CREATE TABLE IF NOT EXISTS problems (
    run_id    TEXT NOT NULL REFERENCES runs (run_id) ON DELETE CASCADE,
    channel   TEXT NOT NULL,
    code      TEXT NOT NULL,
    message   TEXT NOT NULL,
    severity  TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS problems_run ON problems (run_id);
CREATE TABLE IF NOT EXISTS failures (
    source_file       TEXT PRIMARY KEY,
    source_sha256     TEXT NOT NULL DEFAULT '',
    source_size       INTEGER,
    source_mtime_ns   INTEGER,
    fieldkit_version  TEXT NOT NULL,
    ingested_at       TEXT NOT NULL,
    channel           TEXT NOT NULL DEFAULT '',
    code              TEXT NOT NULL DEFAULT 'ingest_failed',
    error             TEXT NOT NULL
);
"""

RUN_COLUMNS: tuple[str, ...] = (
    "run_id",
    "campaign",
    "controller",
    "run_index",
    "source_file",
    "source_sha256",
    "source_size",
    "source_mtime_ns",
    "fieldkit_version",
    "ingested_at",
    "meta_json",
    "quality_json",
    "status",
    "error",
    "data_path",
    "n_samples",
    "usable",
)
"""Columns of the ``runs`` table, in order."""

PROBLEM_COLUMNS: tuple[str, ...] = ("run_id", "channel", "code", "message", "severity")
"""Columns of the ``problems`` table, in order."""

FAILURE_COLUMNS: tuple[str, ...] = (
    "source_file",
    "source_sha256",
    "source_size",
    "source_mtime_ns",
    "fieldkit_version",
    "ingested_at",
    "channel",
    "code",
    "error",
)
"""Columns of the ``failures`` table, in order."""

_TABLES: dict[str, tuple[str, ...]] = {
    "runs": RUN_COLUMNS,
    "problems": PROBLEM_COLUMNS,
    "failures": FAILURE_COLUMNS,
}


@dataclass(frozen=True)
class CatalogRow:
    """One row of the ``runs`` table."""

    run_id: str
    campaign: str | None
    controller: str | None
    run_index: int | None
    source_file: str
    source_sha256: str
    source_size: int | None
    """Size of the source file [bytes]."""
    source_mtime_ns: int | None
    """Modification time of the source file [ns since the Unix epoch]."""
    fieldkit_version: str
    ingested_at: str
    """Ingest time, UTC, ISO 8601."""
    meta_json: str
    quality_json: str
    status: str
    """``"ok"`` (schema version 1 also held ``"failed"`` rows; see :class:`Failure`)."""
    error: str = ""
    data_path: str = ""
    """Parquet file, relative to the store root (``""`` for failures)."""
    n_samples: int = 0
    usable: bool = False

    @property
    def meta(self) -> dict[str, Any]:
        """The run metadata (decoded ``meta_json``)."""
        out: dict[str, Any] = json.loads(self.meta_json)
        return out

    @property
    def quality(self) -> list[dict[str, Any]]:
        """The quality flags (decoded ``quality_json``)."""
        out: list[dict[str, Any]] = json.loads(self.quality_json)
        return out

    def as_tuple(self) -> tuple[Any, ...]:
        """Values in :data:`RUN_COLUMNS` order, as SQLite stores them."""
        return tuple(
            int(self.usable) if name == "usable" else getattr(self, name) for name in RUN_COLUMNS
        )

    @classmethod
    def from_sql(cls, values: Sequence[Any]) -> CatalogRow:
        """Build from a ``SELECT`` of :data:`RUN_COLUMNS`."""
        data = dict(zip(RUN_COLUMNS, values, strict=True))
        data["usable"] = bool(data["usable"])
        return cls(**data)


@dataclass(frozen=True)
class Failure:
    """One row of the ``failures`` table: a recording that could not be ingested."""

    source_file: str
    source_sha256: str
    source_size: int | None
    """Size of the source file [bytes]."""
    source_mtime_ns: int | None
    """Modification time of the source file [ns since the Unix epoch]."""
    fieldkit_version: str
    ingested_at: str
    """Time of the attempt, UTC, ISO 8601."""
    channel: str
    """Topic or channel at fault, ``""`` when unknown."""
    code: str
    error: str

    @property
    def status(self) -> str:
        """Always ``"failed"`` (the counterpart of :attr:`CatalogRow.status`)."""
        return "failed"

    def as_tuple(self) -> tuple[Any, ...]:
        """Values in :data:`FAILURE_COLUMNS` order."""
        return tuple(getattr(self, name) for name in FAILURE_COLUMNS)

    @classmethod
    def from_sql(cls, values: Sequence[Any]) -> Failure:
        """Build from a ``SELECT`` of :data:`FAILURE_COLUMNS`."""
        return cls(**dict(zip(FAILURE_COLUMNS, values, strict=True)))


@dataclass(frozen=True)
class Problem:
    """One row of the ``problems`` table."""

    run_id: str
    channel: str
    code: str
    message: str
    severity: str = "warning"


class Catalog:
    """The SQLite catalog of a run store.

    Parameters
    ----------
    path
        The ``catalog.sqlite`` file; created with its tables if missing.

    Notes
    -----
    A connection is opened per process (SQLite connections must not cross ``fork``), so one
    ``Catalog`` may be shipped to pool workers.
    """

    def __init__(self, path: Path | str) -> None:
        self.path = Path(path)
        self._conn: sqlite3.Connection | None = None
        self._pid = -1
        conn = self._connection()
        try:  # every statement is idempotent (IF NOT EXISTS); executescript commits itself
            conn.executescript(_SCHEMA)
        except sqlite3.Error as err:
            raise StoreError(
                f"catalog {self.path}: cannot create its tables ({err}); is it an SQLite "
                "file written by fieldkit?"
            ) from err
        with self.transaction() as conn:
            (version,) = conn.execute("PRAGMA user_version").fetchone()
            if version == 1:
                _migrate_v1(conn)
            elif version not in (0, SCHEMA_VERSION):
                raise StoreError(
                    f"catalog {self.path}: schema version {version}, this fieldkit reads "
                    f"versions 1 to {SCHEMA_VERSION}; use the fieldkit that wrote it, or "
                    "re-ingest into a new store"
                )
            if version != SCHEMA_VERSION:
                conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path}

    def __setstate__(self, state: Mapping[str, Any]) -> None:
        self.path = Path(state["path"])
        self._conn = None
        self._pid = -1

    def __repr__(self) -> str:
        return f"Catalog({str(self.path)!r})"

    # --- connection ------------------------------------------------------------------
    def _connection(self) -> sqlite3.Connection:
        if self._conn is None or self._pid != os.getpid():
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                conn = sqlite3.connect(
                    self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None
                )  # autocommit; transactions are explicit (BEGIN IMMEDIATE)
                conn.execute("PRAGMA journal_mode=WAL")
                conn.execute("PRAGMA synchronous=FULL")
                conn.execute("PRAGMA foreign_keys=ON")
            except sqlite3.Error as err:
                raise StoreError(
                    f"catalog {self.path}: cannot open ({err}); check the path and that "
                    "the file is an SQLite database"
                ) from err
            self._conn = conn
            self._pid = os.getpid()
        return self._conn

    def checkpoint(self) -> None:
        """Move the write-ahead log into the database file, so that the file alone holds the
        catalog (its size and hash fingerprint the content, as a report's provenance records
        them) while other processes keep their connections open."""
        try:
            self._connection().execute("PRAGMA wal_checkpoint(TRUNCATE)").fetchall()
        except sqlite3.Error as err:
            raise StoreError(f"catalog {self.path}: cannot checkpoint ({err})") from err

    def close(self) -> None:
        """Close this process's connection (reopened on next use)."""
        if self._conn is not None and self._pid == os.getpid():
            self._conn.close()
        self._conn = None

    @contextmanager
    def transaction(self) -> Iterator[sqlite3.Connection]:
        """One write transaction (``BEGIN IMMEDIATE`` ... ``COMMIT``, rolled back on error)."""
        conn = self._connection()
        try:
            conn.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as err:
            raise StoreError(f"catalog {self.path}: cannot start a transaction ({err})") from err
        try:
            yield conn
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        try:
            conn.execute("COMMIT")
        except sqlite3.Error as err:
            raise StoreError(f"catalog {self.path}: commit failed ({err})") from err

    def _query(self, sql: str, params: Iterable[Any] = ()) -> list[tuple[Any, ...]]:
        try:
            return list(self._connection().execute(sql, tuple(params)).fetchall())
        except sqlite3.Error as err:
            raise StoreError(f"catalog {self.path}: query failed ({err})") from err

    # --- writes ----------------------------------------------------------------------
    def upsert(self, row: CatalogRow, problems: Iterable[Problem]) -> None:
        """Insert or replace one run's row and all its problems in one transaction.

        An ``ok`` row also removes the failure recorded for the same source file, which
        is superseded.
        """
        with self.transaction() as conn:
            self._write(conn, row, problems)

    def insert_new(
        self, row: CatalogRow, problems: Iterable[Problem], publish: Callable[[], None]
    ) -> bool:
        """Insert a run that has no row yet, calling ``publish`` under the write lock first.

        In one transaction: if a row for ``row.run_id`` exists, nothing happens and the
        result is False. Otherwise ``publish()`` (which moves the run's file into place)
        runs, then the row and its problems are written and committed. A process killed
        inside leaves the file without a row (the transaction rolls back), never a row
        describing other bytes; concurrent writers of one run id are serialised.
        """
        with self.transaction() as conn:
            if conn.execute("SELECT 1 FROM runs WHERE run_id = ?", (row.run_id,)).fetchone():
                return False
            publish()
            self._write(conn, row, problems)
        return True

    @staticmethod
    def _write(conn: sqlite3.Connection, row: CatalogRow, problems: Iterable[Problem]) -> None:
        placeholders = ", ".join("?" for _ in RUN_COLUMNS)
        if row.status != "ok":
            raise StoreError(
                f"catalog: run {row.run_id!r} has status {row.status!r}; failures go to the "
                "failures table (Catalog.record_failure)"
            )
        conn.execute("DELETE FROM problems WHERE run_id = ?", (row.run_id,))
        conn.execute("DELETE FROM failures WHERE source_file = ?", (row.source_file,))
        conn.execute(
            f"INSERT OR REPLACE INTO runs ({', '.join(RUN_COLUMNS)}) VALUES ({placeholders})",
            row.as_tuple(),
        )
        conn.executemany(
            "INSERT INTO problems (run_id, channel, code, message, severity) "
            "VALUES (?, ?, ?, ?, ?)",
            [(p.run_id, p.channel, p.code, p.message, p.severity) for p in problems],
        )

    def record_failure(self, failure: Failure) -> None:
        """Insert or replace the failure of one source file (one transaction)."""
        placeholders = ", ".join("?" for _ in FAILURE_COLUMNS)
        with self.transaction() as conn:
            conn.execute(
                f"INSERT OR REPLACE INTO failures ({', '.join(FAILURE_COLUMNS)}) "
                f"VALUES ({placeholders})",
                failure.as_tuple(),
            )

    def delete(self, run_id: str) -> None:
        """Remove one run's row and its problems (one transaction)."""
        with self.transaction() as conn:
            conn.execute("DELETE FROM problems WHERE run_id = ?", (run_id,))
            conn.execute("DELETE FROM runs WHERE run_id = ?", (run_id,))

    # --- reads -----------------------------------------------------------------------
    def row(self, run_id: str) -> CatalogRow | None:
        """The row of one run id, or ``None``."""
        rows = self._query(f"SELECT {', '.join(RUN_COLUMNS)} FROM runs WHERE run_id = ?", [run_id])
        return CatalogRow.from_sql(rows[0]) if rows else None

    def rows(
        self,
        *,
        status: str | None = None,
        campaign: str | None = None,
        controller: str | None = None,
        source_file: str | None = None,
        source_sha256: str | None = None,
    ) -> list[CatalogRow]:
        """Rows matching every given filter, ordered by campaign, controller, run index."""
        where: list[str] = []
        params: list[Any] = []
        for name, value in (
            ("status", status),
            ("campaign", campaign),
            ("controller", controller),
            ("source_file", source_file),
            ("source_sha256", source_sha256),
        ):
            if value is not None:
                where.append(f"{name} = ?")
                params.append(value)
        sql = f"SELECT {', '.join(RUN_COLUMNS)} FROM runs"
        if where:
            sql += " WHERE " + " AND ".join(where)
        sql += " ORDER BY campaign, controller, run_index, run_id"
        return [CatalogRow.from_sql(r) for r in self._query(sql, params)]

    def failures(self, source_file: str | None = None) -> list[Failure]:
        """Recorded failures (of one source file, or all), ordered by source file."""
        sql = f"SELECT {', '.join(FAILURE_COLUMNS)} FROM failures"
        params: list[Any] = []
        if source_file is not None:
            sql += " WHERE source_file = ?"
            params.append(source_file)
        sql += " ORDER BY source_file"
        return [Failure.from_sql(r) for r in self._query(sql, params)]

    def problems(self, run_id: str | None = None) -> list[Problem]:
        """Problems of one run, or of all runs."""
        sql = "SELECT run_id, channel, code, message, severity FROM problems"
        params: list[Any] = []
        if run_id is not None:
            sql += " WHERE run_id = ?"
            params.append(run_id)
        sql += " ORDER BY run_id, rowid"
        return [Problem(*r) for r in self._query(sql, params)]

    def to_pandas(self, table: str = "runs") -> pd.DataFrame:
        """A whole table (``"runs"``, ``"problems"`` or ``"failures"``) as a DataFrame."""
        cols = _TABLES.get(table)
        if cols is None:
            raise StoreError(
                f"catalog {self.path}: no table {table!r}; tables: {', '.join(_TABLES)}"
            )
        rows = self._query(f"SELECT {', '.join(cols)} FROM {table}")  # names from _TABLES
        return pd.DataFrame(rows, columns=list(cols))


def _migrate_v1(conn: sqlite3.Connection) -> None:
    """Move schema version 1's failure rows (``runs`` rows of status ``failed``) and their
    problems to the ``failures`` table, inside the caller's transaction."""
    legacy = conn.execute(
        "SELECT run_id, source_file, source_sha256, source_size, source_mtime_ns, "
        "fieldkit_version, ingested_at, error FROM runs WHERE status = 'failed'"
    ).fetchall()
    for run_id, src, sha, size, mtime, version, at, error in legacy:
        first = conn.execute(
            "SELECT channel, code FROM problems WHERE run_id = ? ORDER BY rowid LIMIT 1",
            (run_id,),
        ).fetchone()
        channel, code = first if first else ("", "ingest_failed")
        conn.execute(
            f"INSERT OR REPLACE INTO failures ({', '.join(FAILURE_COLUMNS)}) "
            f"VALUES ({', '.join('?' for _ in FAILURE_COLUMNS)})",
            (src, sha or "", size, mtime, version, at, channel, code, error),
        )
        conn.execute("DELETE FROM problems WHERE run_id = ?", (run_id,))
        conn.execute("DELETE FROM runs WHERE run_id = ?", (run_id,))
