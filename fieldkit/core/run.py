"""The run: the unit everything in fieldkit speaks of.

A :class:`Run` is one drive over the test section with one controller: metadata, a table of
calibrated channels on one time base, each with its unit, and quality flags. Ingest produces
it from a recording (MCAP, ROS 1/2 bag, CSV), the synthetic campaign produces it through the
same ingest path, the store keeps it and analysis reads it. Nothing downstream knows which
format a run came from.

Times: the table's ``t`` column is float seconds from the run's start (analysis time); the
absolute start is ``RunMeta.start_time_ns`` (integer nanoseconds since the Unix epoch, as in
the recording).
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import pandas as pd

from fieldkit.core.errors import AnalysisError
from fieldkit.core.schema import Error, as_float_list
from fieldkit.core.signals import CORNERS

STANDARD_CHANNELS: Mapping[str, str] = {
    "t": "s",
    "body_acc": "m/s^2",
    "pitch_acc": "rad/s^2",
    "roll_acc": "rad/s^2",
    "pitch_rate": "rad/s",
    "roll_rate": "rad/s",
    "pitch": "rad",
    "roll": "rad",
    "speed": "m/s",
    "distance": "m",
    **{f"corner_acc_{c}": "m/s^2" for c in CORNERS},
    **{f"defl_{c}": "m" for c in CORNERS},
    **{f"defl_vel_{c}": "m/s" for c in CORNERS},
    **{f"pressure_{c}": "Pa" for c in CORNERS},
    **{f"valve_cmd_{c}": "V" for c in CORNERS},
    "oil_temperature": "degC",
    "seat_acc_x": "m/s^2",
    "seat_acc_y": "m/s^2",
    "seat_acc_z": "m/s^2",
}
"""The analysis channels a calibrated run may hold, with their units. ``body_acc`` is the
vertical acceleration at the centre of mass with gravity and tilt removed; pitch and roll
follow the sign conventions of :mod:`fieldkit.core.signals`. ``seat_acc_x/y/z`` are a
recorded seat accelerometer in the body frame (x forward, y left, z up), as it reads:
where present, the operator's exposure uses them instead of the rigid-body estimate at
the seat position (``docs/exposure.md``)."""

VALVE_LOG_KEY = "valve_log"
"""``RunMeta.extra`` key saying what the run's ``valve_cmd_*`` channels hold: ``"command"``
(the valve command the vehicle computer issued, before the valve's latency and spool lag)
or ``"spool"`` (the spool opening); absent means ``"spool"``."""
VALVE_LOGS: tuple[str, str] = ("spool", "command")
"""Values of :data:`VALVE_LOG_KEY`."""
SEAT_POSITION_KEY = "seat_position_m"
"""``RunMeta.extra`` key of the operator's seat position ``[x, y, z]`` [m] in the body frame
(x forward of the centre of mass, y left, z up), from ``[seat] position_m`` of the
campaign plan or the channel map."""
SEAT_POSITION_SOURCE_KEY = "seat_position_source"
"""``RunMeta.extra`` key saying where :data:`SEAT_POSITION_KEY` came from (the file)."""
SEAT_POSITION_LIMIT_M = 20.0
"""Largest distance of a seat coordinate from the centre of mass [m]: a sprayer is a few
metres long, so a larger value is in the wrong unit (millimetres) or frame."""


def seat_position(value: Any, *, where: str, error: Error) -> tuple[float, float, float]:
    """``value`` as a seat position ``(x, y, z)`` [m]: a list of three finite numbers (or its
    JSON text, as a recording's string metadata holds it), each within
    :data:`SEAT_POSITION_LIMIT_M` of the centre of mass (``where`` names the file and key in
    the error ``error`` builds)."""
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            raise error(f"{where} must be [x, y, z] in metres, got {value[:60]!r}") from None
    x, y, z = as_float_list(value, where=where, error=error, length=3)
    for axis, v in zip("xyz", (x, y, z), strict=True):
        if abs(v) > SEAT_POSITION_LIMIT_M:
            raise error(
                f"{where} {axis} = {v:g} is more than {SEAT_POSITION_LIMIT_M:g} m from the "
                "centre of mass; give [x, y, z] in metres in the body frame"
            )
    return (x, y, z)


@dataclass(frozen=True)
class RunMeta:
    """What is known about a run besides its signals."""

    run_id: str
    """Unique id within the store, e.g. ``"demo/passive/07"``."""
    campaign: str
    """Campaign name."""
    controller: str
    """Controller name as logged (``passive``, ``bp-ts``, ``afsa-bp-ts``, ...)."""
    run_index: int
    """Index of the run within its controller's series, from 0."""
    target_speed_mps: float
    """Planned ground speed [m/s]."""
    start_time_ns: int
    """Start of the run, integer nanoseconds since the Unix epoch."""
    oil_temperature_start_degc: float | None = None
    """Hydraulic oil temperature at the start of the run [degC], if logged."""
    source_file: str = ""
    """Path of the recording the run was ingested from."""
    source_sha256: str = ""
    """SHA-256 of the source file's bytes (hex)."""
    extra: Mapping[str, Any] = field(default_factory=dict)
    """Everything else the recording's metadata holds (operator notes, firmware, sprayer,
    section, seed for synthetic runs ...), as JSON-able values."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        out = dataclasses.asdict(self)
        out["extra"] = dict(self.extra)
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunMeta:
        """Inverse of :meth:`to_dict`; unknown keys go to ``extra``."""
        names = {f.name for f in dataclasses.fields(cls)}
        known = {k: v for k, v in data.items() if k in names}
        extra = dict(known.pop("extra", {}) or {})
        extra.update({k: v for k, v in data.items() if k not in names})
        return cls(**known, extra=extra)


@dataclass(frozen=True)
class QualityFlag:
    """One quality finding about a run."""

    code: str
    """Machine-readable code: ``saturation``, ``dropout``, ``out_of_range``,
    ``speed_band``, ``truncated``, ``clock``, ``duplicate_stamps``, ``gap`` ..."""
    channel: str
    """Channel or topic concerned (``""`` for the whole run)."""
    message: str
    """What was found, for a person."""
    severity: str = "warning"
    """``"info"``, ``"warning"`` (usable with care) or ``"error"`` (not usable)."""


@dataclass
class Run:
    """A calibrated run: metadata, one table of channels on one time base, quality flags."""

    meta: RunMeta
    data: pd.DataFrame
    """Channels as columns; ``t`` [s] from the run's start, uniformly sampled."""
    units: dict[str, str] = field(default_factory=dict)
    """Unit of each column (defaults from :data:`STANDARD_CHANNELS`)."""
    quality: list[QualityFlag] = field(default_factory=list)

    def __post_init__(self) -> None:
        if "t" not in self.data.columns:
            raise AnalysisError(f"run {self.meta.run_id!r}: the table has no 't' column")
        for col in self.data.columns:
            if col not in self.units and col in STANDARD_CHANNELS:
                self.units[col] = STANDARD_CHANNELS[col]

    @property
    def usable(self) -> bool:
        """True when no quality flag has severity ``"error"``."""
        return not any(q.severity == "error" for q in self.quality)

    @property
    def fs_hz(self) -> float:
        """Sample rate of the table [Hz]."""
        t = self.data["t"].to_numpy()
        if len(t) < 2:
            raise AnalysisError(f"run {self.meta.run_id!r}: fewer than two samples")
        return float((len(t) - 1) / (t[-1] - t[0]))

    def channel(self, name: str) -> pd.Series:
        """One channel by name, with an error that names the run and the channels held."""
        if name not in self.data.columns:
            held = ", ".join(map(str, self.data.columns))
            raise AnalysisError(
                f"run {self.meta.run_id!r} has no channel {name!r}; it holds: {held}"
            )
        return self.data[name]
