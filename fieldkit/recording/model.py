"""The raw recording data model: what every reader returns and every writer takes.

A :class:`Recording` is one file's content, independent of its format: run metadata, the
sensor calibration, and one stream per topic. Times are integer nanoseconds (``int64``):
``log_time_ns`` is when the logger wrote a message (the recorder's clock), ``stamp_ns`` is
the message's header stamp (the sensor's or DAQ's clock). Analog DAQ streams hold raw
volts [V]; everything else is in the SI units of its ROS message (the IMU in m/s^2, rad/s,
tesla; temperatures in degC as ``sensor_msgs/msg/Temperature`` defines).

Nothing downstream of a reader knows which format a recording came from.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import NDArray

from fieldkit.core.errors import RecordingError
from fieldkit.sensors.calibration import Calibration

MetaValue = str | int | float | bool

METADATA_FIELDS: Mapping[str, type] = {
    "run_id": str,
    "campaign": str,
    "controller": str,
    "run_index": int,
    "target_speed_mps": float,
    "start_time_ns": int,
    "oil_temperature_start_degc": float,
    "operator_notes": str,
    "firmware_version": str,
    "controller_version": str,
    "sprayer": str,
    "section": str,
    "seed": int,
    "synthetic": bool,
    "fieldkit_version": str,
}
"""The ``run`` metadata keys fieldkit knows, with their types. Names follow
:class:`fieldkit.core.run.RunMeta`; units are in the names. Other keys are kept as strings."""

RUN_METADATA_NAME = "run"
"""Name of the MCAP metadata record (and key prefix elsewhere) holding the run metadata."""
RUN_PROPERTY = "fieldkit.run"
"""Where formats of named properties hold the run metadata: ``fieldkit.run.<key>`` entries
(TDMS root properties, the MDF header comment's ``<common_properties>``); the whole run
document as JSON under this name itself (fieldkit's exports)."""


def encode_metadata(meta: Mapping[str, MetaValue]) -> dict[str, str]:
    """Metadata as the string map MCAP metadata records and bag custom data hold."""
    out: dict[str, str] = {}
    for key, value in meta.items():
        if isinstance(value, bool):
            out[key] = "true" if value else "false"
        elif isinstance(value, float):
            out[key] = repr(value)
        else:
            out[key] = str(value)
    return out


METADATA_BOUNDS: Mapping[str, tuple[float, float]] = {
    "run_index": (0, 1_000_000),
    "target_speed_mps": (0.0, 100.0),
    "start_time_ns": (0, 2**63 - 1),
    "oil_temperature_start_degc": (-100.0, 300.0),
    "seed": (-(2**63), 2**64 - 1),
}
"""The range each numeric ``run`` metadata key must lie in (units in the names): a run index
within a series, a ground speed up to 100 m/s, a start time in int64 nanoseconds since the
Unix epoch, an oil temperature in degC, a seed of at most 64 bits."""
MAX_METADATA_KEYS = 1000
"""Most keys a ``run`` metadata record may hold."""
MAX_METADATA_KEY_CHARS = 256
"""Longest key of the ``run`` metadata [characters]."""
MAX_METADATA_VALUE_CHARS = 65536
"""Longest value of the ``run`` metadata [characters] (operator notes included)."""


def decode_metadata(raw: Any, *, source: str = "") -> dict[str, MetaValue]:
    """Inverse of :func:`encode_metadata`: known keys get their type, others stay strings.

    Every field is checked against :data:`METADATA_FIELDS` and :data:`METADATA_BOUNDS`: the
    record is a map of strings to strings of bounded number and length, a known key holds a
    value of its type within its range, and numbers are finite.

    Raises
    ------
    RecordingError
        If the record or a key holds a value of the wrong shape, type or range (names the
        file and the key).
    """
    where = source or "<recording>"
    if not isinstance(raw, Mapping):
        raise RecordingError(
            f"{where}: the run metadata must be a map of names to strings, got {type(raw).__name__}"
        )
    if len(raw) > MAX_METADATA_KEYS:
        raise RecordingError(
            f"{where}: the run metadata holds {len(raw)} keys; at most {MAX_METADATA_KEYS} "
            "are allowed"
        )
    out: dict[str, MetaValue] = {}
    for key, text in raw.items():
        if not isinstance(key, str) or not 0 < len(key) <= MAX_METADATA_KEY_CHARS:
            raise RecordingError(
                f"{where}: run metadata key {str(key)[:40]!r} must be a name of 1 to "
                f"{MAX_METADATA_KEY_CHARS} characters"
            )
        if not isinstance(text, str):
            raise RecordingError(
                f"{where}: run metadata {key!r} must be a string in the file, "
                f"got {type(text).__name__}"
            )
        if len(text) > MAX_METADATA_VALUE_CHARS:
            raise RecordingError(
                f"{where}: run metadata {key!r} is {len(text)} characters long; at most "
                f"{MAX_METADATA_VALUE_CHARS} are allowed"
            )
        out[key] = _decode_value(key, text, where)
    return out


_KIND_WORDS: dict[type, str] = {
    bool: "'true' or 'false'",
    int: "an integer",
    float: "a number",
}
"""How a metadata error names the type a key needs."""


def _decode_value(key: str, text: str, where: str) -> MetaValue:
    kind = METADATA_FIELDS.get(key, str)
    shown = text if len(text) <= 40 else text[:37] + "..."
    value: MetaValue
    try:
        if kind is bool:
            if text not in ("true", "false"):
                raise ValueError(text)
            return text == "true"
        if kind is int:
            if len(text.strip()) > 40:  # longer than any int64; int() of it is slow
                raise ValueError(text)
            value = int(text)
        elif kind is float:
            value = float(text)
            if not math.isfinite(value):
                raise RecordingError(f"{where}: run metadata {key!r} = {shown!r} is not finite")
        else:
            return text
    except ValueError as err:
        raise RecordingError(
            f"{where}: run metadata {key!r} = {shown!r} is not {_KIND_WORDS[kind]}; "
            "fix the recording's run metadata"
        ) from err
    lo, hi = METADATA_BOUNDS.get(key, (-math.inf, math.inf))
    if not lo <= value <= hi:
        raise RecordingError(
            f"{where}: run metadata {key!r} = {shown!r} is outside its range [{lo:g}, {hi:g}]; "
            "fix the recording's run metadata"
        )
    return value


@dataclass(frozen=True)
class ReadProblem:
    """Something wrong found while reading, where the rest of the file is still usable."""

    file: str
    """Path of the file."""
    topic: str
    """Topic concerned, ``""`` for the file as a whole."""
    what: str
    """What is wrong, for a person."""
    where: str = ""
    """Where: a byte offset, a message index or a log time."""

    def __str__(self) -> str:
        topic = f" [{self.topic}]" if self.topic else ""
        where = f" at {self.where}" if self.where else ""
        return f"{self.file}{topic}{where}: {self.what}"


@dataclass(frozen=True)
class Truncation:
    """Where a truncated file's readable part ends."""

    byte_offset: int
    """Offset in the file [bytes] up to which records could be read."""
    log_time_ns: int | None
    """Log time of the last complete message recovered [ns], None if there was none."""
    what: str
    """How the file ends, e.g. ``"cut inside a chunk"``."""


@dataclass
class MessageStream:
    """All messages of one topic: one row per message.

    ``fields`` maps a field name (see :data:`fieldkit.recording.messages.FIELD_MAP`) to an
    array of shape ``(n,)`` or ``(n, k)``; its unit is in ``units``.
    """

    topic: str
    msgtype: str
    log_time_ns: NDArray[np.int64]
    """Log time of each message [ns]."""
    stamp_ns: NDArray[np.int64]
    """Header stamp of each message [ns] (equal to log time when the type has no header)."""
    fields: dict[str, NDArray[Any]]
    frame_id: str = ""
    units: dict[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.log_time_ns.shape[0])

    def __getitem__(self, name: str) -> NDArray[Any]:
        if name not in self.fields:
            held = ", ".join(self.fields) or "none"
            raise RecordingError(
                f"topic {self.topic!r} ({self.msgtype}) has no field {name!r}; fields: {held}"
            )
        return self.fields[name]

    def to_pandas(self) -> pd.DataFrame:
        """One row per message: ``stamp_ns``, ``log_time_ns`` and every field (vector
        fields as ``name.0``, ``name.1``, ...)."""
        cols: dict[str, NDArray[Any]] = {"stamp_ns": self.stamp_ns, "log_time_ns": self.log_time_ns}
        for name, value in self.fields.items():
            v = np.asarray(value)
            if v.ndim == 1:
                cols[name] = v
            else:
                cols.update({f"{name}.{j}": v[:, j] for j in range(v.shape[1])})
        return pd.DataFrame(cols)

    @property
    def rate_hz(self) -> float:
        """Mean message rate from the header stamps [Hz] (0 for fewer than 2 messages)."""
        if len(self) < 2:
            return 0.0
        return float((len(self) - 1) / ((self.stamp_ns[-1] - self.stamp_ns[0]) * 1e-9))


@dataclass
class AnalogStream:
    """Raw DAQ volts of several channels sampled together (``fieldkit_msgs/msg/AnalogBlock``).

    One row per sample. ``stamp_ns[k]`` is the DAQ time of sample ``k`` (its block's header
    stamp plus its index in the block times the sample period); ``log_time_ns[k]`` is its
    block's log time plus the same offset, so both clocks are per sample and strictly
    increasing in a good file.
    """

    topic: str
    channels: tuple[str, ...]
    sample_period_ns: int
    """Time between two samples of one channel [ns]."""
    stamp_ns: NDArray[np.int64]
    log_time_ns: NDArray[np.int64]
    volts: NDArray[np.float32]
    """Raw volts [V], shape ``(n_samples, n_channels)``; a foreign TDMS/MDF group's values
    as stored, in :attr:`units`."""
    block_starts: NDArray[np.int64]
    """Index of the first sample of each block (length = number of blocks)."""
    frame_id: str = ""
    msgtype: str = "fieldkit_msgs/msg/AnalogBlock"
    units: dict[str, str] = field(default_factory=dict)
    """Channel -> unit as the file states it (a foreign TDMS/MDF group's engineering units);
    empty for fieldkit's own DAQ stream, whose values are volts [V]."""

    def __len__(self) -> int:
        return int(self.stamp_ns.shape[0])

    def channel(self, name: str) -> NDArray[np.float32]:
        """Volts of one channel [V]."""
        if name not in self.channels:
            held = ", ".join(self.channels)
            raise RecordingError(
                f"topic {self.topic!r} has no analog channel {name!r}; channels: {held}"
            )
        return self.volts[:, self.channels.index(name)]

    def to_pandas(self) -> pd.DataFrame:
        """One row per sample: ``stamp_ns``, ``log_time_ns`` and the volts of each channel."""
        df = pd.DataFrame(self.volts, columns=list(self.channels))
        df.insert(0, "log_time_ns", self.log_time_ns)
        df.insert(0, "stamp_ns", self.stamp_ns)
        return df

    @property
    def rate_hz(self) -> float:
        """Nominal sample rate [Hz]."""
        return 1e9 / self.sample_period_ns

    @property
    def n_values(self) -> int:
        """Number of samples times channels (the decoder's unit of throughput)."""
        return int(self.volts.size)


Stream = MessageStream | AnalogStream


@dataclass
class Recording:
    """One recording, whatever its file format.

    Readers return it (:func:`fieldkit.recording.open_recording`); writers take it
    (:func:`fieldkit.recording.write_recording`).
    """

    metadata: dict[str, MetaValue]
    """Run metadata (keys in :data:`METADATA_FIELDS`, others as strings)."""
    calibration: Calibration | None
    """Sensor calibration shipped with the file (the MCAP attachment), if any."""
    streams: dict[str, Stream]
    """Streams by topic."""
    source: str = ""
    """Path the recording was read from (``""`` for one built in memory)."""
    format: str = ""
    """``"mcap"``, ``"rosbag1"``, ``"rosbag2"``, ``"csv"``, ``"mdf4"``, ``"mdf3"``, ``"tdms"``,
    ``"blf"`` or ``"asc"`` once read."""
    problems: list[ReadProblem] = field(default_factory=list)
    truncated_at: Truncation | None = None
    """Set when the file ends early; the streams hold its readable part."""

    def stream(self, topic: str) -> Stream:
        """The stream of ``topic``.

        Raises
        ------
        RecordingError
            Naming the file, the topic, the topics held and any read problem of that topic.
        """
        if topic in self.streams:
            return self.streams[topic]
        held = ", ".join(sorted(self.streams)) or "none"
        why = [p.what for p in self.problems if p.topic == topic]
        whole = [p for p in self.problems if not p.topic]  # file-wide damage: often the cause
        why += [f"{p.what} at {p.where}" if p.where else p.what for p in whole]
        if self.truncated_at is not None:
            cut = self.truncated_at
            why.append(f"the file is readable only up to byte {cut.byte_offset}: {cut.what}")
        reason = f" ({'; '.join(why)})" if why else ""
        raise RecordingError(
            f"{self.source or '<recording>'}: topic {topic!r} is missing{reason}; "
            f"topics held: {held}"
        )

    def messages(self, topic: str) -> MessageStream:
        """The :class:`MessageStream` of ``topic`` (error if missing or analog)."""
        s = self.stream(topic)
        if not isinstance(s, MessageStream):
            raise RecordingError(f"{self.source}: topic {topic!r} is an analog block stream")
        return s

    def analog(self, topic: str = "/daq/analog") -> AnalogStream:
        """The :class:`AnalogStream` of ``topic`` (error if missing or not analog)."""
        s = self.stream(topic)
        if not isinstance(s, AnalogStream):
            raise RecordingError(
                f"{self.source}: topic {topic!r} holds {s.msgtype}, not analog blocks"
            )
        return s

    def require(self, *topics: str) -> None:
        """Raise a :class:`RecordingError` naming the file if any of ``topics`` is missing."""
        for topic in topics:
            self.stream(topic)

    @property
    def start_ns(self) -> int:
        """Earliest log time over all streams [ns]."""
        firsts = [int(s.log_time_ns[0]) for s in self.streams.values() if len(s)]
        if not firsts:
            raise RecordingError(f"{self.source}: the recording holds no messages")
        return min(firsts)

    @property
    def end_ns(self) -> int:
        """Latest log time over all streams [ns]."""
        lasts = [int(s.log_time_ns[-1]) for s in self.streams.values() if len(s)]
        if not lasts:
            raise RecordingError(f"{self.source}: the recording holds no messages")
        return max(lasts)

    @property
    def duration_s(self) -> float:
        """Span of log times [s]."""
        return (self.end_ns - self.start_ns) * 1e-9

    def summary(self) -> str:
        """A short text: file, format, run id and one line per topic."""
        head = f"{self.source or '<recording>'} ({self.format or 'in memory'})"
        lines = [f"{head} run {self.metadata.get('run_id', '?')}"]
        for topic in sorted(self.streams):
            s = self.streams[topic]
            lines.append(f"  {topic:<28} {s.msgtype:<36} {len(s):>8} rows {s.rate_hz:8.1f} Hz")
        if self.truncated_at is not None:
            lines.append(f"  truncated at byte {self.truncated_at.byte_offset}")
        lines.extend(f"  problem: {p}" for p in self.problems)
        return "\n".join(lines)
