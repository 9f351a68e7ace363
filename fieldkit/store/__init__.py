"""The run store: partitioned Parquet (one file per run) plus an SQLite catalog.

:mod:`.runstore` holds the layout and the writes, :mod:`.catalog` the catalog tables,
:mod:`.fingerprint` a store's content hash. The consistency rules: ``docs/ingest.md``.
"""

from fieldkit.store.catalog import Catalog, CatalogRow, Failure, Problem
from fieldkit.store.runstore import (
    RunStore,
    StoreCheck,
    run_from_arrow,
    run_to_arrow,
    runs_from_store,
    validate_run_name,
    worker_store,
)

__all__ = [
    "Catalog",
    "CatalogRow",
    "Failure",
    "Problem",
    "RunStore",
    "StoreCheck",
    "run_from_arrow",
    "run_to_arrow",
    "runs_from_store",
    "validate_run_name",
    "worker_store",
]
