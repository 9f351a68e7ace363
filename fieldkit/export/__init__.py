"""Runs out of the store, into the files other tools read: CSV (Excel), Parquet, MDF4
(asammdf's GUI), TDMS and an SI MCAP (PlotJuggler, Foxglove).

:func:`export_run` writes one run, :func:`export_store` a controller's runs or a whole
store into a folder; formats and layouts: ``docs/export.md``.
"""

from fieldkit.export._common import ExportError
from fieldkit.export.front import FORMATS, export_run, export_store, run_file_name, select_runs

__all__ = ["FORMATS", "ExportError", "export_run", "export_store", "run_file_name", "select_runs"]
