"""A run as one Parquet file, its units in the schema.

The layout is the store's own (:func:`fieldkit.store.runstore.run_to_arrow`): every column
field carries ``unit`` in its field metadata, and the schema metadata holds the run's
metadata (``fieldkit.meta``), units (``fieldkit.units``), quality flags
(``fieldkit.quality``) as JSON and the fieldkit version, so pandas, Polars, DuckDB and Spark
read the values and pyarrow reads the units without fieldkit.
"""

from __future__ import annotations

from pathlib import Path

import pyarrow.parquet as pq

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.run import Run
from fieldkit.store.runstore import PARQUET_COMPRESSION, run_to_arrow


def write_parquet(run: Run, path: Path) -> Path:
    """Write ``run`` to ``path`` as Parquet (zstd; atomically) and return the path."""
    table = run_to_arrow(run)
    with atomic_path(path, durable=False, mode=NEW_FILE_MODE) as tmp:
        pq.write_table(table, tmp, compression=PARQUET_COMPRESSION)
    return path
