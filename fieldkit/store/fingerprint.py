"""A store's content as one digest, to show that two executors wrote the same store.

:func:`store_fingerprint` hashes every visible file under ``runs/`` (path relative to the
store and SHA-256 of its bytes) and the catalog's *content*: the ``runs`` rows sorted by run
id, the ``problems`` and the ``failures`` rows sorted, each as canonical JSON. Left out,
because they are not results but facts about the write: the ``ingested_at`` column (the
wall-clock time of the commit) and SQLite's page layout and row order (which follow the
order the workers happened to commit in). Two stores with the same fingerprint hold the
same runs, byte for byte, with the same catalog rows.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fieldkit.store.runstore import RunStore

VOLATILE_COLUMNS: tuple[str, ...] = ("ingested_at",)
"""Catalog columns left out of the fingerprint (when the write happened, not what)."""


@dataclass(frozen=True)
class StoreFingerprint:
    """Digests of a store's files and catalog content."""

    files: dict[str, str]
    """SHA-256 of each Parquet file, by path relative to the store root."""
    catalog_sha256: str
    """SHA-256 of the catalog's canonical content (see the module docstring)."""
    n_runs: int
    """``ok`` rows in the catalog."""

    @property
    def sha256(self) -> str:
        """One digest of files and catalog together."""
        h = hashlib.sha256()
        for rel, sha in sorted(self.files.items()):
            h.update(f"{rel}\0{sha}\n".encode())
        h.update(self.catalog_sha256.encode())
        return h.hexdigest()

    def differences(self, other: StoreFingerprint) -> list[str]:
        """What differs from ``other``, for a person (empty when equal)."""
        out = [
            f"{rel}: {'missing here' if rel not in self.files else 'missing there' if rel not in other.files else 'other bytes'}"  # noqa: E501
            for rel in sorted(set(self.files) | set(other.files))
            if self.files.get(rel) != other.files.get(rel)
        ]
        if self.catalog_sha256 != other.catalog_sha256:
            out.append("catalog content differs")
        return out


def _canonical(rows: list[tuple[Any, ...]], columns: tuple[str, ...]) -> list[str]:
    keep = [i for i, c in enumerate(columns) if c not in VOLATILE_COLUMNS]
    return sorted(json.dumps([r[i] for i in keep], sort_keys=True, ensure_ascii=True) for r in rows)


def store_fingerprint(store: RunStore | str | Path) -> StoreFingerprint:
    """The fingerprint of a store (read-only)."""
    from fieldkit.core.atomic import TEMP_MARK, sha256_file
    from fieldkit.store.catalog import FAILURE_COLUMNS, PROBLEM_COLUMNS, RUN_COLUMNS
    from fieldkit.store.runstore import RunStore

    st = store if isinstance(store, RunStore) else RunStore(store)
    files = {
        p.relative_to(st.root).as_posix(): sha256_file(p)
        for p in sorted(st.runs_dir.rglob("*"))
        if p.is_file() and not p.name.startswith(TEMP_MARK)
    }
    runs = st.catalog.to_pandas("runs")
    tables = (
        ("runs", runs, RUN_COLUMNS),
        ("problems", st.catalog.to_pandas("problems"), PROBLEM_COLUMNS),
        ("failures", st.catalog.to_pandas("failures"), FAILURE_COLUMNS),
    )
    h = hashlib.sha256()
    for name, frame, cols in tables:
        rows = [tuple(_plain(v) for v in r) for r in frame.itertuples(index=False)]
        for line in _canonical(rows, cols):
            h.update(f"{name}\0{line}\n".encode())
    n_ok = int((runs["status"] == "ok").sum()) if len(runs) else 0
    return StoreFingerprint(files, h.hexdigest(), n_ok)


def _plain(value: Any) -> Any:
    """A catalog value as JSON takes it (numpy scalars and NaN made plain)."""
    if hasattr(value, "item"):
        value = value.item()
    if isinstance(value, float) and value != value:
        return None
    return value
