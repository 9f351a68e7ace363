"""The fieldkit error hierarchy.

Every error fieldkit raises on purpose derives from :class:`FieldkitError`. Each stage has
its own subclass; a message names the file, run or channel, says what is wrong and what to
do. Errors from lower layers (mcap, rosbags, pandas, numpy) are wrapped where they cross
into fieldkit: ``raise RecordingError(...) from err``. The CLI prints a ``FieldkitError`` as
one line and exits non-zero, never with a traceback.
"""

from __future__ import annotations


class FieldkitError(Exception):
    """Root of every error fieldkit raises on purpose."""


class ParameterError(FieldkitError, ValueError):
    """A parameter set, preset name or option value is invalid."""


class SimulationError(FieldkitError):
    """The simulation could not run or diverged."""


class RoadError(FieldkitError, ValueError):
    """A road specification is invalid."""


class ControllerError(FieldkitError):
    """A controller could not be built, loaded or run."""


class TrainingError(FieldkitError):
    """Training a fuzzy neural network failed."""


class RecordingError(FieldkitError):
    """A recording cannot be read or written.

    The message names the file (and topic or channel where one is at fault).
    """


class CalibrationError(FieldkitError):
    """A sensor calibration is missing or inconsistent."""


class IngestError(FieldkitError):
    """A recording could not be ingested into the run store."""


class StoreError(FieldkitError):
    """The run store or its catalog is missing, corrupt or inconsistent."""


class AnalysisError(FieldkitError):
    """An analysis step got data it cannot work with."""


class ReportError(FieldkitError):
    """A report could not be written."""


def unknown_name(kind: str, name: str, valid: list[str] | tuple[str, ...]) -> ParameterError:
    """Build the standard 'unknown preset' error that lists the valid names.

    Parameters
    ----------
    kind
        What was looked up, e.g. ``"sprayer preset"``.
    name
        The name that was asked for.
    valid
        The names that exist.
    """
    listed = ", ".join(sorted(valid))
    return ParameterError(f"unknown {kind} {name!r}; valid names are: {listed}")
