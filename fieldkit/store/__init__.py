"""The run store: partitioned Parquet (one file per run) plus an SQLite catalog.

See :mod:`fieldkit.store.runstore` for the layout and the consistency rules and
:mod:`fieldkit.store.catalog` for the catalog tables.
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
