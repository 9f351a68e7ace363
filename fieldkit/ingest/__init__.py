"""Ingest: recordings in, calibrated runs on one time base out, into the run store.

``decode`` (:mod:`fieldkit.recording`) -> calibrate volts to SI (the recording's
calibration) -> one time base (:mod:`.timebase`) -> anti-aliased resampling to the analysis
rate -> derived signals (:mod:`.derive`) -> quality flags (:mod:`.quality`) ->
:class:`fieldkit.store.RunStore`. :func:`ingest_path` does one recording,
:func:`ingest_directory` a directory of them on an executor (:mod:`.tasks`).
Derivations: ``docs/ingest.md``.
"""

from fieldkit.ingest.batch import BatchReport, find_recordings, ingest_directory
from fieldkit.ingest.pipeline import (
    ANALYSIS_RATE_HZ,
    IngestOptions,
    IngestReport,
    Topics,
    ingest_path,
    recording_to_run,
)
from fieldkit.ingest.quality import QualityThresholds

__all__ = [
    "ANALYSIS_RATE_HZ",
    "BatchReport",
    "IngestOptions",
    "IngestReport",
    "QualityThresholds",
    "Topics",
    "find_recordings",
    "ingest_directory",
    "ingest_path",
    "recording_to_run",
]
