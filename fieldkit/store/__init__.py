"""The run store: partitioned Parquet (one file per run) plus an SQLite catalog.

See :mod:`fieldkit.store.runstore` for the layout and the consistency rules and
:mod:`fieldkit.store.catalog` for the catalog tables.
"""

from fieldkit.store.atomic import atomic_path, atomic_write_bytes, sha256_file
from fieldkit.store.catalog import Catalog, CatalogRow, Failure, Problem
from fieldkit.store.runstore import (
    RunStore,
    StoreCheck,
    run_from_arrow,
    run_to_arrow,
    validate_run_name,
)

__all__ = [
    "Catalog",
    "CatalogRow",
    "Failure",
    "Problem",
    "RunStore",
    "StoreCheck",
    "atomic_path",
    "atomic_write_bytes",
    "run_from_arrow",
    "run_to_arrow",
    "sha256_file",
    "validate_run_name",
]
