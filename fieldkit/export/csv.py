"""A run as CSV for Excel and scripts: one header line ``name [unit]``, time from the run's
start in seconds, ``.`` decimal, ``,`` separator.

The file is plain UTF-8 without a byte-order mark: every fieldkit unit is ASCII
(``m/s^2``, ``degC``, ``Pa``), so every code page Excel may guess reads it the same, while a
BOM would glue itself to the first column name in tools that read the header as text
(numpy, ``csv`` without ``utf-8-sig``, fieldkit's own format sniffing). Values are written
with the shortest repr that reads back to the same float64 (exact round trip); a missing
value is an empty field. The run's metadata has no place in a CSV: it stays in the store
(and in the other formats).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.run import Run
from fieldkit.export._common import TIME_CHANNEL, channels, time_s, unit, values

NO_UNIT = "-"
"""What the brackets of a dimensionless channel's header hold."""


def header(name: str, unit_text: str) -> str:
    """The column header of a channel: ``"body_acc [m/s^2]"``."""
    return f"{name} [{unit_text or NO_UNIT}]"


def write_csv(run: Run, path: Path) -> Path:
    """Write ``run`` to ``path`` as CSV (atomically) and return the path."""
    cols = {header(TIME_CHANNEL, "s"): time_s(run)}
    for name in channels(run):
        cols[header(name, unit(run, name))] = values(run, name)
    table = pd.DataFrame(cols)
    with atomic_path(path, durable=False, mode=NEW_FILE_MODE) as tmp:
        table.to_csv(tmp, index=False, encoding="utf-8", lineterminator="\n")
    return path
