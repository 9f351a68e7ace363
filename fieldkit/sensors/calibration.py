"""Sensor calibration: the per-channel volts <-> SI transfer that ingest applies.

A :class:`Calibration` travels with every recording fieldkit writes (the MCAP attachment
``calibration.json``, a ``/fieldkit/calibration`` message in bags, a sidecar in CSV). It is
what the test engineer's calibration sheet says: a linear transfer per channel,
``volts = offset_v + gain_v_per_unit * value``, the rated measuring range and output span,
and the DAQ resolution. A sensor's unknown bias is, by definition, not in it.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fieldkit.core.errors import CalibrationError

ATTACHMENT_NAME = "calibration.json"
"""File name of the calibration attachment in an MCAP recording."""
MEDIA_TYPE = "application/json"
"""Media type of the calibration attachment."""
FORMAT_VERSION = 1
"""Version of the calibration JSON layout."""


@dataclass(frozen=True)
class ChannelCalibration:
    """Linear transfer of one analog channel: ``volts = offset_v + gain_v_per_unit * value``."""

    channel: str
    """Channel name in the recording, e.g. ``acc_fl``."""
    kind: str
    """Sensor kind: ``accelerometer``, ``displacement``, ``pressure`` or ``valve_command``."""
    unit: str
    """SI unit of the engineering value (``m/s^2``, ``m``, ``Pa``, ``V``)."""
    gain_v_per_unit: float
    """Sensitivity [V per unit]."""
    offset_v: float
    """Output at an engineering value of zero [V]."""
    range_lo: float
    """Lower end of the rated measuring range [unit]."""
    range_hi: float
    """Upper end of the rated measuring range [unit]."""
    volts_lo: float
    """Output at ``range_lo`` [V] (the sensor saturates here)."""
    volts_hi: float
    """Output at ``range_hi`` [V] (the sensor saturates here)."""
    lsb_v: float = 0.0
    """Quantisation step of the DAQ channel [V] (0 if unknown)."""
    model: str = ""
    """Maker and model, as on the calibration sheet."""

    def __post_init__(self) -> None:
        if not np.isfinite(self.gain_v_per_unit) or self.gain_v_per_unit == 0.0:
            raise CalibrationError(
                f"channel {self.channel!r}: gain {self.gain_v_per_unit} V/{self.unit} must be "
                "finite and non-zero"
            )
        if not self.range_lo < self.range_hi:
            raise CalibrationError(
                f"channel {self.channel!r}: range [{self.range_lo}, {self.range_hi}] "
                f"{self.unit} is empty"
            )

    def from_volts(self, volts: ArrayLike) -> NDArray[np.float64]:
        """Engineering value [unit] of raw volts [V] (ingest direction)."""
        return (np.asarray(volts, dtype=np.float64) - self.offset_v) / self.gain_v_per_unit

    def to_volts(self, value: ArrayLike) -> NDArray[np.float64]:
        """Ideal output [V] for an engineering value [unit] (no saturation, no noise)."""
        return self.offset_v + self.gain_v_per_unit * np.asarray(value, dtype=np.float64)

    def saturated(self, volts: ArrayLike) -> NDArray[np.bool_]:
        """True where the output sits at (within one LSB of) an end of its span."""
        v = np.asarray(volts, dtype=np.float64)
        tol = max(self.lsb_v, 1e-6)
        lo, hi = min(self.volts_lo, self.volts_hi), max(self.volts_lo, self.volts_hi)
        return (v <= lo + tol) | (v >= hi - tol)

    def out_of_range(self, volts: ArrayLike, margin_v: float = 0.1) -> NDArray[np.bool_]:
        """True where the volts lie outside the rated span by more than ``margin_v`` [V].

        Such a reading is not a measurement: a broken wire (a 1-5 V live zero reads 0 V), a
        short to supply, or a wrong channel.
        """
        v = np.asarray(volts, dtype=np.float64)
        lo, hi = min(self.volts_lo, self.volts_hi), max(self.volts_lo, self.volts_hi)
        return (v < lo - margin_v) | (v > hi + margin_v)

    @property
    def step(self) -> float:
        """Quantisation step in engineering units [unit] (0 if the LSB is unknown)."""
        return abs(self.lsb_v / self.gain_v_per_unit)


@dataclass(frozen=True)
class Calibration:
    """The calibration of every analog channel of a recording."""

    channels: tuple[ChannelCalibration, ...]
    sensor_set: str = ""
    """Name of the sensor set it was made for (e.g. ``table5``)."""
    notes: dict[str, str] = field(default_factory=dict)
    """Free text: calibration date, who, DAQ model ..."""

    def __post_init__(self) -> None:
        names = [c.channel for c in self.channels]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise CalibrationError(f"calibration lists channels more than once: {dup}")

    def __iter__(self) -> Iterator[ChannelCalibration]:
        return iter(self.channels)

    def __len__(self) -> int:
        return len(self.channels)

    def __contains__(self, channel: object) -> bool:
        return any(c.channel == channel for c in self.channels)

    def __getitem__(self, channel: str) -> ChannelCalibration:
        for c in self.channels:
            if c.channel == channel:
                return c
        held = ", ".join(c.channel for c in self.channels)
        raise CalibrationError(
            f"no calibration for channel {channel!r}; the calibration holds: {held}"
        )

    @property
    def names(self) -> tuple[str, ...]:
        """Channel names in order."""
        return tuple(c.channel for c in self.channels)

    def apply(self, channel: str, volts: ArrayLike) -> NDArray[np.float64]:
        """Engineering value [unit] of ``channel``'s raw volts."""
        return self[channel].from_volts(volts)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "format": "fieldkit.calibration",
            "version": FORMAT_VERSION,
            "sensor_set": self.sensor_set,
            "notes": dict(self.notes),
            "channels": [asdict(c) for c in self.channels],
        }

    def to_json(self) -> str:
        """The JSON text stored as the recording's calibration (stable key order)."""
        return json.dumps(self.to_dict(), indent=1, sort_keys=True)

    @classmethod
    def from_json(cls, text: str | bytes, *, source: str = "") -> Calibration:
        """Parse the JSON written by :meth:`to_json`.

        Raises
        ------
        CalibrationError
            Naming ``source`` when the text is not a fieldkit calibration.
        """
        where = source or "<calibration>"
        try:
            data = json.loads(text)
        except (ValueError, UnicodeDecodeError) as err:
            raise CalibrationError(f"{where}: the calibration is not valid JSON: {err}") from err
        if not isinstance(data, dict) or data.get("format") != "fieldkit.calibration":
            raise CalibrationError(f"{where}: not a fieldkit calibration (no 'format' key)")
        if data.get("version") != FORMAT_VERSION:
            raise CalibrationError(
                f"{where}: calibration version {data.get('version')!r} is not supported "
                f"(this fieldkit reads version {FORMAT_VERSION})"
            )
        try:
            channels = tuple(ChannelCalibration(**c) for c in data["channels"])
            return cls(channels, str(data.get("sensor_set", "")), dict(data.get("notes", {})))
        except (KeyError, TypeError) as err:
            raise CalibrationError(f"{where}: a calibration entry is malformed: {err}") from err
