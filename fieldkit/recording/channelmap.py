"""Channel maps: how a foreign recording's topics and columns become fieldkit's channels.

A channel map is a small TOML file (example: ``recordings/channelmap.example.toml``)::

    version = 1
    time_base = "header"            # "header": message stamps; "log": the logger's clock

    [imu]                           # sensor_msgs/msg/Imu on any topic ...
    topic = "/sensors/imu/data"
    mount_rpy_deg = [180.0, 0.0, 90.0]   # ... mounted in any orientation (or mount_matrix)
    orientation = "estimate"        # "recorded" (default) or "estimate": see below

    [mag]
    topic = "/sensors/imu/mag"      # sensor_msgs/msg/MagneticField, same mount as the IMU

    [topics]                        # contract topic = source topic (renames)
    "/vehicle/speed" = "/can/speed"

    [analog]                        # fieldkit channel = source channel
    topic = "/logger/analog"        # an AnalogBlock topic or a TDMS/MDF group (omit for CSV)
    channels = { acc_fl = "AI0", acc_fr = "AI1",          # volts, through the calibration
                 press_fl = { name = "P FL", unit = "bar", scale = 1.0, offset = 0.0,
                              range = [0.0, 3.0e7] } }    # engineering units -> SI

    calibration = "table5"          # a sensor-set preset, or calibration_file = "cal.json"

    [csv]                           # only for CSV files without a fieldkit sidecar
    time_column = "time"
    time_unit = "s"                 # s, ms, us or ns
    time_origin_ns = 0              # added to the time column
    imu = { linear_acceleration = ["ax", "ay", "az"], angular_velocity = ["gx", "gy", "gz"],
            orientation = ["qx", "qy", "qz", "qw"] }

    [can]                           # CAN logs (.blf, .asc): the bus's DBC, relative to the map
    dbc = "sprayer.dbc"
    speed = { message = "GroundSpeed", signal = "speed", unit = "km/h" }  # -> /vehicle/speed

    [seat]                          # the operator's seat, body frame: x forward of the
    position_m = [1.8, 0.0, 1.0]    # centre of mass, y left, z up [m]

A channel entry that is a table names a channel a foreign logger stores in engineering
units: ``value * scale + offset`` is in ``unit`` (default: the unit the file states), which
:data:`fieldkit.core.units.SI_UNITS` converts to SI; the channel then carries an identity
calibration entry (``range`` in SI, else unbounded). An IMU logged as channels of a TDMS/MDF
group is mapped with ``[imu] group = "/IMU"``, ``fields = { linear_acceleration = [x, y, z],
angular_velocity = [x, y, z], magnetic_field = [...], orientation = [qx, qy, qz, qw] }`` and
``units = { linear_acceleration = "g", angular_velocity = "deg/s" }`` (default: the file's
units, else SI); it becomes ``/imu`` (and ``/imu/mag``) in the body frame.

The mount is the orientation of the IMU's axes in the body frame (x forward, y left, z up):
``mount_rpy_deg = [roll, pitch, yaw]`` means ``R_body_imu = Rz(yaw) Ry(pitch) Rx(roll)``;
``mount_matrix`` gives ``R_body_imu`` itself (rows: body axes), so ``v_body = R v_imu``.
Vectors (acceleration, rates, field) are rotated into the body frame and the orientation
becomes the body's: ``q_world_body = q_world_imu * conj(q_body_imu)``.

``[imu] orientation = "estimate"`` asks ingest to estimate the orientation from the
accelerometer, gyro and ``[mag]`` (:mod:`fieldkit.ingest.orientation`) even where the file
has quaternions (a cheap onboard fusion); ``"recorded"`` (default) uses them and estimates
only where they are absent, zero or not unit. The request reaches ingest as the recording
metadata ``imu_orientation = "estimate"``.

``[seat] position_m`` is where the operator sits, for the whole-body vibration exposure
(``docs/exposure.md``); it reaches the run's metadata as ``seat_position_m`` (replacing one
the recording holds). A seat accelerometer is mapped as analog channels ``seat_acc_x``,
``seat_acc_y``, ``seat_acc_z`` (body frame, m/s^2 or a unit such as ``"g"``).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core import schema as _schema
from fieldkit.core.errors import FieldkitError, RecordingError
from fieldkit.core.files import read_bounded_bytes
from fieldkit.core.run import SEAT_POSITION_KEY, SEAT_POSITION_SOURCE_KEY, seat_position
from fieldkit.core.schema import Error, load_toml
from fieldkit.core.units import SI_UNITS, si_conversion
from fieldkit.recording import schemas
from fieldkit.recording.csv import numbers, read_table
from fieldkit.recording.messages import FIELD_MAP
from fieldkit.recording.model import AnalogStream, MessageStream, MetaValue, Recording, Stream
from fieldkit.sensors.calibration import Calibration, ChannelCalibration
from fieldkit.sensors.imu import quat_from_rpy, quat_multiply

TIME_BASES = ("header", "log")
_TIME_UNITS = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}
_KEYS = (
    "version",
    "time_base",
    "imu",
    "mag",
    "topics",
    "analog",
    "calibration",
    "calibration_file",
    "csv",
    "can",
    "seat",
)
"""Keys of a channel map's top level."""
_IMU_KEYS = ("topic", "mount_rpy_deg", "mount_matrix", "orientation", "group", "fields", "units")
IMU_ORIENTATIONS = ("recorded", "estimate")
"""Values of ``[imu] orientation``."""
IMU_ORIENTATION_KEY = "imu_orientation"
"""Recording metadata key :meth:`ChannelMap.apply` sets to ``"estimate"`` when the map asks
for the estimate (ingest reads it: :mod:`fieldkit.ingest.orientation`)."""
_CSV_KEYS = ("time_column", "time_unit", "time_origin_ns", "imu")
_CAN_KEYS = ("dbc", "speed")
_CAN_SPEED_KEYS = ("message", "signal", "unit")
SPEED_UNITS = {unit: f for unit, (si, f, _) in SI_UNITS.items() if si == "m/s"}
"""Speed unit -> its value in m/s (the speeds of :data:`fieldkit.core.units.SI_UNITS`), for
``[can] speed``."""
CALIBRATION_MAX_BYTES = 4 * 1024**2
"""Largest calibration file a channel map may name [bytes]; one is a few kilobytes."""


def quat_from_matrix(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternion ``(x, y, z, w)`` of a rotation matrix (Shepperd's method)."""
    m = np.asarray(r, dtype=np.float64)
    tr = np.trace(m)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    out = np.asarray(q, dtype=np.float64)
    return np.asarray(out / np.linalg.norm(out), dtype=np.float64)


def matrix_from_rpy(roll: float, pitch: float, yaw: float) -> NDArray[np.float64]:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` (angles [rad])."""
    cr, sr, cp, sp, cy, sy = (
        np.cos(roll),
        np.sin(roll),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(yaw),
        np.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class ImuMount:
    """Where the IMU's axes point in the body frame."""

    matrix: tuple[tuple[float, float, float], ...] = ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0))
    """``R_body_imu``: ``v_body = R v_imu``."""

    @property
    def r(self) -> NDArray[np.float64]:
        """The matrix as an array."""
        return np.asarray(self.matrix, dtype=np.float64)

    def to_body(self, imu: MessageStream, topic: str) -> MessageStream:
        """The IMU (or magnetometer) stream expressed in the body frame, renamed ``topic``."""
        r = self.r
        fields: dict[str, NDArray[Any]] = {}
        for name, value in imu.fields.items():
            if name == "orientation":
                q_bi = quat_from_matrix(r)
                conj = np.array([-q_bi[0], -q_bi[1], -q_bi[2], q_bi[3]])
                fields[name] = quat_multiply(np.asarray(value, dtype=np.float64), conj[None, :])
            elif np.ndim(value) == 2 and np.shape(value)[1] == 3:
                fields[name] = np.asarray(value, dtype=np.float64) @ r.T
            else:
                fields[name] = value
        return replace(imu, topic=topic, fields=fields, frame_id="base_link")


@dataclass(frozen=True)
class ChannelMap:
    """A parsed channel map (see the module docstring for the TOML layout)."""

    source: str = ""
    time_base: str = "header"
    imu_topic: str | None = None
    mag_topic: str | None = None
    mount: ImuMount = ImuMount()
    imu_orientation: str = "recorded"
    imu_group: str | None = None
    """``[imu] group``: a TDMS/MDF group (analog topic) whose channels hold the IMU."""
    imu_fields: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """``[imu] fields``: IMU field -> the group's channels of its axes (x, y, z[, w])."""
    imu_units: dict[str, str] = field(default_factory=dict)
    """``[imu] units``: IMU field -> the unit its channels are in (default: the file's)."""
    """``[imu] orientation``: ``"recorded"`` (the file's quaternions, estimated only where
    absent, zero or not unit) or ``"estimate"`` (estimated even where they exist)."""
    topics: dict[str, str] = field(default_factory=dict)
    """Contract topic -> source topic."""
    analog_topic: str | None = None
    analog_channels: dict[str, str] = field(default_factory=dict)
    """fieldkit channel -> source channel (block channel name or CSV column)."""
    analog_foreign: dict[str, ForeignChannel] = field(default_factory=dict)
    """fieldkit channel -> its engineering-unit entry (``{ name, unit, scale, offset,
    range }``): such channels reach ingest in SI with an identity calibration."""
    calibration: Calibration | None = None
    csv: dict[str, Any] = field(default_factory=dict)
    dbc_path: Path | None = None
    """``[can] dbc``: the DBC that decodes CAN logs (relative to the map), or None."""
    can_speed: CanSpeed | None = None
    """``[can] speed``: the DBC signal that becomes ``/vehicle/speed``."""
    seat_position_m: tuple[float, float, float] | None = None
    """``[seat] position_m``: the operator's seat ``(x, y, z)`` in the body frame [m]."""

    @classmethod
    def load(cls, path: str | Path) -> ChannelMap:
        """Read a channel map TOML file (a regular file of at most 1 MiB).

        Raises
        ------
        RecordingError
            Naming the file and the key that is wrong.
        """
        data = load_toml(path, what="channel map", error=RecordingError)
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "<channel map>") -> ChannelMap:
        """Build from the parsed TOML (``source`` names it in errors).

        Every key is checked: an unknown key is an error naming the nearest valid one, and
        every value must have its type (see the module docstring for the layout).

        Raises
        ------
        RecordingError
            Naming ``source``, the table and the key, what is wrong and what is valid.
        """

        def bad(what: str) -> RecordingError:
            return RecordingError(f"channel map {source}: {what}")

        top = _schema.as_table(data, where="the map", error=bad)
        _schema.check_keys(top, _KEYS, where="the top level", error=bad)
        version = _schema.as_int(top.get("version", 1), where="version", error=bad)
        if version != 1:
            raise bad(f"version {version!r} is not supported (use 1)")
        time_base = _schema.as_str(top.get("time_base", "header"), where="time_base", error=bad)
        if time_base not in TIME_BASES:
            raise bad(f"time_base {time_base!r} must be one of {TIME_BASES}")
        imu = _sub_table(top, "imu", _IMU_KEYS, bad)
        imu_topic = _optional_str(imu, "topic", "[imu]", bad)
        imu_group, imu_fields, imu_units = _imu_group(imu, bad)
        mount = _mount(imu, bad)
        imu_orientation = _optional_str(imu, "orientation", "[imu]", bad) or "recorded"
        if imu_orientation not in IMU_ORIENTATIONS:
            raise bad(
                f"[imu] orientation {imu_orientation!r} must be one of {IMU_ORIENTATIONS} "
                '("estimate": ingest estimates it from the accelerometer and gyro)'
            )
        mag = _sub_table(top, "mag", ("topic",), bad)
        mag_topic = _optional_str(mag, "topic", "[mag]", bad)
        topics = _schema.as_str_map(top.get("topics", {}), where="[topics]", error=bad)
        analog = _sub_table(top, "analog", ("topic", "channels"), bad)
        analog_topic = _optional_str(analog, "topic", "[analog]", bad)
        channels, foreign = _analog_entries(analog.get("channels", {}), bad)
        csv = _csv_section(top, bad)
        dbc_path, can_speed = _can_section(top, source, bad)
        seat = _sub_table(top, "seat", ("position_m",), bad)
        seat_m = (
            seat_position(seat["position_m"], where="[seat] position_m", error=bad)
            if "position_m" in seat
            else None
        )
        if "calibration" in top and "calibration_file" in top:
            raise bad("gives both calibration and calibration_file; give one")
        calibration = None
        try:
            if "calibration" in top:
                from fieldkit.sensors import sensor_set

                preset = _schema.as_str(top["calibration"], where="calibration", error=bad)
                calibration = sensor_set(preset).calibration()
            elif "calibration_file" in top:
                name = _schema.as_str(top["calibration_file"], where="calibration_file", error=bad)
                cal = Path(source).parent / name
                text = read_bounded_bytes(
                    cal,
                    max_bytes=CALIBRATION_MAX_BYTES,
                    what="calibration file",
                    error=RecordingError,
                )
                calibration = Calibration.from_json(text, source=str(cal))
        except (RecursionError, ValueError) as err:
            raise bad(f"calibration: the calibration file is malformed: {err}") from err
        except FieldkitError as err:
            if str(err).startswith(f"channel map {source}:"):
                raise
            raise bad(f"calibration: {err}") from err
        return cls(
            source=source,
            time_base=time_base,
            imu_topic=imu_topic,
            mag_topic=mag_topic,
            mount=mount,
            imu_orientation=imu_orientation,
            imu_group=imu_group,
            imu_fields=imu_fields,
            imu_units=imu_units,
            topics=topics,
            analog_topic=analog_topic,
            analog_channels=channels,
            analog_foreign=foreign,
            calibration=calibration,
            csv=csv,
            dbc_path=dbc_path,
            can_speed=can_speed,
            seat_position_m=seat_m,
        )

    def apply(self, rec: Recording) -> Recording:
        """The recording with the contract's topics and channels (the source is untouched).

        Raises
        ------
        RecordingError
            Naming the file, the map and the topic or channel that is missing.
        """
        streams: dict[str, Stream] = {}
        used: set[str] = set()
        where = f"{rec.source} (channel map {self.source})"
        if self.imu_topic:
            imu = _need(rec, self.imu_topic, where)
            if not isinstance(imu, MessageStream) or imu.msgtype != schemas.IMU:
                raise RecordingError(f"{where}: topic {self.imu_topic!r} is not {schemas.IMU}")
            streams["/imu"] = self.mount.to_body(imu, "/imu")
            used.add(self.imu_topic)
        if self.imu_group:
            streams.update(self._imu_from_group(rec, where))
            used.add(self.imu_group)
        if self.mag_topic:
            mag = _need(rec, self.mag_topic, where)
            if not isinstance(mag, MessageStream):
                raise RecordingError(f"{where}: topic {self.mag_topic!r} is not a message stream")
            streams["/imu/mag"] = self.mount.to_body(mag, "/imu/mag")
            used.add(self.mag_topic)
        for contract, src in self.topics.items():
            s = _need(rec, src, where)
            streams[contract] = replace(s, topic=contract)
            used.add(src)
        if self.can_speed is not None:
            streams["/vehicle/speed"] = self.can_speed.twist(rec, where)
            used.add(self.can_speed.topic)
        if self.analog_topic:
            a = _need(rec, self.analog_topic, where)
            if not isinstance(a, AnalogStream):
                raise RecordingError(f"{where}: topic {self.analog_topic!r} is not analog blocks")
            streams["/daq/analog"] = self._analog(a, where)
            used.add(self.analog_topic)
        for topic, s in rec.streams.items():
            if topic not in used and topic not in streams:
                streams[topic] = s
        if self.time_base == "log":
            streams = {t: replace(s, stamp_ns=s.log_time_ns.copy()) for t, s in streams.items()}
        return replace(
            rec,
            metadata=self._metadata(rec.metadata),
            streams=streams,
            calibration=self._with_identity(
                rec.calibration if rec.calibration is not None else self.calibration,
                streams.get("/daq/analog"),
            ),
        )

    def _metadata(self, base: Mapping[str, MetaValue]) -> dict[str, MetaValue]:
        """``base`` with what the map states for ingest: the orientation request and the
        seat position (JSON text ``[x, y, z]`` [m], as string metadata holds it)."""
        metadata = dict(base)
        if self.imu_orientation == "estimate":
            metadata[IMU_ORIENTATION_KEY] = "estimate"
        if self.seat_position_m is not None:
            metadata[SEAT_POSITION_KEY] = json.dumps(list(self.seat_position_m))
            metadata[SEAT_POSITION_SOURCE_KEY] = f"channel map {Path(self.source).name} [seat]"
        return metadata

    def _imu_from_group(self, rec: Recording, where: str) -> dict[str, MessageStream]:
        """``/imu`` (and ``/imu/mag``) from the channels of ``[imu] group``, in SI units and
        the body frame."""
        assert self.imu_group is not None
        a = _need(rec, self.imu_group, where)
        if not isinstance(a, AnalogStream):
            raise RecordingError(f"{where}: [imu] group {self.imu_group!r} is not a channel group")
        names = [c for cols in self.imu_fields.values() for c in cols]
        missing = [c for c in names if c not in a.channels]
        if missing:
            raise RecordingError(
                f"{where}: [imu] fields name channels {missing} that group {a.topic!r} does "
                f"not have; it has {list(a.channels)}; fix the names in [imu] fields"
            )
        fields: dict[str, NDArray[Any]] = {}
        for name, cols in self.imu_fields.items():
            given = {self.imu_units.get(name, a.units.get(c, IMU_SI_UNITS[name])) for c in cols}
            if len(given) > 1:
                raise RecordingError(
                    f"{where}: [imu] {name} channels {list(cols)} are in different units "
                    f'{sorted(given)}; give units = {{ {name} = "..." }}'
                )
            unit = given.pop()
            conv = si_conversion(unit)
            if conv is None or conv[0] != IMU_SI_UNITS[name]:
                raise RecordingError(
                    f"{where}: [imu] {name} is in unit {unit!r}, which is not a unit of "
                    f"{IMU_SI_UNITS[name] or 'a unit quaternion'}; give units = {{ {name} = ... }}"
                )
            values = np.stack([a.channel(c).astype(np.float64) for c in cols], axis=1)
            values = values * conv[1] + conv[2]
            if name == "orientation":  # float32 in the file: back to unit norm
                norm = np.linalg.norm(values, axis=1, keepdims=True)
                values = np.divide(values, norm, out=np.zeros_like(values), where=norm > 0)
            fields[name] = values
        out: dict[str, MessageStream] = {}
        mag = fields.pop("magnetic_field", None)
        si_units = {k: IMU_SI_UNITS[k] for k in fields if IMU_SI_UNITS[k]}
        t, lt = a.stamp_ns.copy(), a.log_time_ns.copy()
        imu = MessageStream("/imu", schemas.IMU, lt, t, fields, units=si_units)
        out["/imu"] = self.mount.to_body(imu, "/imu")
        if mag is not None:
            m = MessageStream(
                "/imu/mag", schemas.MAGNETIC_FIELD, lt.copy(), t.copy(), {"magnetic_field": mag},
                units={"magnetic_field": "T"},
            )  # fmt: skip
            out["/imu/mag"] = self.mount.to_body(m, "/imu/mag")
        return out

    def _analog(self, a: AnalogStream, where: str) -> AnalogStream:
        if not self.analog_channels:
            return replace(a, topic="/daq/analog")
        missing = [src for src in self.analog_channels.values() if src not in a.channels]
        if missing:
            raise RecordingError(
                f"{where}: analog channels {missing} are not in {a.topic!r}; "
                f"it has {list(a.channels)}; fix the names in [analog.channels]"
            )
        idx = [a.channels.index(src) for src in self.analog_channels.values()]
        file_units = {
            ch: a.units[src] for ch, src in self.analog_channels.items() if src in a.units
        }
        mapped = replace(
            a,
            topic="/daq/analog",
            channels=tuple(self.analog_channels),
            volts=np.ascontiguousarray(a.volts[:, idx]),
            units=file_units,
        )
        return self._to_si(mapped, where)

    def _to_si(self, a: AnalogStream, where: str) -> AnalogStream:
        """The mapped stream with its engineering-unit channels scaled and converted to SI
        (``value * scale + offset`` in the entry's unit, then :data:`SI_UNITS`)."""
        if not self.analog_foreign:
            return a
        volts = np.array(a.volts, dtype=np.float32, copy=True)
        units = dict(a.units)
        for ch, entry in self.analog_foreign.items():
            j = a.channels.index(ch)
            unit = entry.unit if entry.unit is not None else a.units.get(ch)
            if unit is None:
                raise RecordingError(
                    f"{where}: channel {entry.name!r} ({ch}) states no unit in the file; "
                    'give unit = "..." in its [analog.channels] entry'
                )
            conv = si_conversion(unit)
            if conv is None:
                raise RecordingError(
                    f"{where}: channel {entry.name!r} ({ch}) is in unit {unit!r}, which "
                    "fieldkit cannot convert to SI; give unit = one of the units in "
                    'docs/formats.md (e.g. "g", "mm", "bar", "deg/s")'
                )
            si_unit, factor, offset = conv
            value = np.asarray(a.volts[:, j], dtype=np.float64) * entry.scale + entry.offset
            with np.errstate(over="ignore", invalid="ignore"):
                volts[:, j] = (value * factor + offset).astype(np.float32)
            units[ch] = si_unit
        return replace(a, volts=volts, units=units)

    def _with_identity(self, base: Calibration | None, analog: Stream | None) -> Calibration | None:
        """``base`` with an identity entry (gain 1, offset 0) for every engineering-unit
        channel of the mapped ``analog`` stream: those channels are in SI already."""
        if not self.analog_foreign or not isinstance(analog, AnalogStream):
            return base
        keep = tuple(c for c in base or () if c.channel not in self.analog_foreign)
        extra = tuple(
            e.identity(ch, analog.units.get(ch, "")) for ch, e in self.analog_foreign.items()
        )
        if base is None:
            return Calibration(extra, "channel map")
        return Calibration(keep + extra, base.sensor_set, dict(base.notes))

    def read_csv(self, path: str | Path) -> Recording:
        """Read a CSV from another logger (no fieldkit sidecar) as this map describes."""
        source = str(path)
        where = f"{source} (channel map {self.source})"
        if not self.csv:
            raise RecordingError(f"{where}: the map has no [csv] section for a CSV without sidecar")
        table = read_table(path)
        tcol = self.csv.get("time_column", "t_ns")
        unit = self.csv.get("time_unit", "ns")
        if unit not in _TIME_UNITS:
            raise RecordingError(f"{where}: time_unit {unit!r} must be one of {list(_TIME_UNITS)}")
        if tcol not in table.columns:
            raise RecordingError(
                f"{where}: no time column {tcol!r}; columns: {list(table.columns)}"
            )
        t_all = self._csv_time(table, tcol, unit, where)
        streams: dict[str, Stream] = {}
        if self.analog_channels:
            cols = list(self.analog_channels.values())
            _columns(table, cols, where)
            rows = table[cols].notna().all(axis=1).to_numpy()
            t = t_all[rows]
            period = int(np.median(np.diff(t))) if len(t) > 1 else 0
            streams["/daq/analog"] = AnalogStream(
                "/daq/analog",
                tuple(self.analog_channels),
                period,
                t,
                t.copy(),
                numbers(table, rows, cols, where, np.float32),
                np.arange(0, len(t), 10, dtype=np.int64),
            )
        imu_cols: dict[str, list[str]] = {k: list(v) for k, v in self.csv.get("imu", {}).items()}
        if imu_cols:
            cols = [c for v in imu_cols.values() for c in v]
            _columns(table, cols, where)
            rows = table[cols].notna().all(axis=1).to_numpy()
            t = t_all[rows]
            fields = {k: numbers(table, rows, v, where, np.float64) for k, v in imu_cols.items()}
            imu = MessageStream("/imu", schemas.IMU, t.copy(), t, fields)
            streams["/imu"] = self.mount.to_body(imu, "/imu")
        if "/daq/analog" in streams:
            a = streams["/daq/analog"]
            assert isinstance(a, AnalogStream)
            streams["/daq/analog"] = self._to_si(a, where)
        calibration = self._with_identity(self.calibration, streams.get("/daq/analog"))
        return Recording(self._metadata({}), calibration, streams, source=source, format="csv")

    def _csv_time(self, table: Any, tcol: str, unit: str, where: str) -> NDArray[np.int64]:
        """The time column in integer nanoseconds (scaled by its unit, origin added)."""
        every = np.ones(len(table), dtype=bool)
        t = numbers(table, every, [tcol], where, np.float64)[:, 0]
        origin = int(self.csv.get("time_origin_ns", 0))
        if abs(origin) >= 2**62:
            raise RecordingError(f"{where}: [csv] time_origin_ns = {origin} is beyond 2**62 ns")
        with np.errstate(invalid="ignore", over="ignore"):
            scaled = np.rint(t * _TIME_UNITS[unit])
        ok = np.isfinite(scaled) & (np.abs(scaled) < 2.0**62)  # int64 holds it plus the origin
        if not ok.all():
            at = int(np.flatnonzero(~ok)[0])
            raise RecordingError(
                f"{where}: line {at + 2}, time column {tcol!r}: {float(t[at])!r} {unit} is "
                "empty or not a time int64 nanoseconds can hold; repair or remove the line"
            )
        return scaled.astype(np.int64) + np.int64(origin)


def _columns(table: Any, cols: list[str], where: str) -> None:
    missing = [c for c in cols if c not in table.columns]
    if missing:
        raise RecordingError(f"{where}: columns {missing} are not in the CSV")


def _need(rec: Recording, topic: str, where: str) -> Stream:
    if topic not in rec.streams:
        held = ", ".join(sorted(rec.streams)) or "none"
        raise RecordingError(f"{where}: topic {topic!r} is missing; topics held: {held}")
    return rec.streams[topic]


def _as_tuple(m: NDArray[np.float64]) -> tuple[tuple[float, float, float], ...]:
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in m)


def _sub_table(top: dict[str, Any], name: str, keys: tuple[str, ...], bad: Error) -> dict[str, Any]:
    table = _schema.as_table(top.get(name, {}), where=f"[{name}]", error=bad)
    _schema.check_keys(table, keys, where=f"[{name}]", error=bad)
    return table


def _optional_str(table: dict[str, Any], key: str, where: str, bad: Error) -> str | None:
    if key not in table:
        return None
    return _schema.as_str(table[key], where=f"{where} {key}", error=bad)


def _mount(imu: dict[str, Any], bad: Error) -> ImuMount:
    if "mount_rpy_deg" in imu and "mount_matrix" in imu:
        raise bad("[imu] gives both mount_rpy_deg and mount_matrix; give one")
    if "mount_rpy_deg" in imu:
        rpy = _schema.as_float_list(
            imu["mount_rpy_deg"],
            where="[imu] mount_rpy_deg [roll, pitch, yaw]",
            error=bad,
            length=3,
        )
        return ImuMount(_as_tuple(matrix_from_rpy(*np.radians(rpy))))
    if "mount_matrix" in imu:
        where = "[imu] mount_matrix"
        raw = imu["mount_matrix"]
        if not isinstance(raw, list) or len(raw) != 3:
            raise bad(f"{where} must be a 3x3 rotation: a list of 3 rows of 3 numbers")
        rows = [
            _schema.as_float_list(r, where=f"{where}[{i}]", error=bad, length=3)
            for i, r in enumerate(raw)
        ]
        m = np.asarray(rows, dtype=np.float64)
        if not np.allclose(m @ m.T, np.eye(3), atol=1e-6) or np.linalg.det(m) < 0:
            raise bad(f"{where} must be a 3x3 rotation (orthonormal, det +1)")
        return ImuMount(_as_tuple(m))
    return ImuMount()


@dataclass(frozen=True)
class CanSpeed:
    """``[can] speed = { message, signal, unit }``: a DBC signal as the vehicle's speed."""

    message: str
    signal: str
    unit: str | None = None
    """Unit of the signal (a key of :data:`SPEED_UNITS`); None: the DBC's."""

    @property
    def topic(self) -> str:
        """The decoded message's topic, ``/can/<message>``."""
        return f"/can/{self.message}"

    def twist(self, rec: Recording, where: str) -> MessageStream:
        """``/vehicle/speed`` (``geometry_msgs/msg/TwistStamped``, linear = [v, 0, 0] [m/s])
        from the decoded message; rows whose signal did not decode are left out."""
        s = _need(rec, self.topic, where)
        if not isinstance(s, MessageStream) or self.signal not in s.fields:
            raise RecordingError(
                f"{where}: [can] speed signal {self.signal!r} is not in topic {self.topic!r}"
            )
        unit = self.unit or s.units.get(self.signal, "")
        if unit not in SPEED_UNITS:
            raise RecordingError(
                f"{where}: [can] speed signal {self.message}.{self.signal} is in {unit!r}, not "
                f"a speed unit; give unit = one of {list(SPEED_UNITS)}"
            )
        v = np.asarray(s.fields[self.signal], dtype=np.float64) * SPEED_UNITS[unit]
        ok = np.isfinite(v)
        zeros = np.zeros((int(ok.sum()), 3))
        linear = zeros.copy()
        linear[:, 0] = v[ok]
        return MessageStream(
            "/vehicle/speed",
            schemas.TWIST_STAMPED,
            s.log_time_ns[ok],
            s.stamp_ns[ok],
            {"linear": linear, "angular": zeros},
            frame_id="base_link",
            units={"linear": "m/s", "angular": "rad/s"},
        )


def _can_section(
    top: dict[str, Any], source: str, bad: Error
) -> tuple[Path | None, CanSpeed | None]:
    """``[can]``: the DBC (relative to the map) and the speed signal, checked in the DBC."""
    from fieldkit.recording.can import load_dbc

    table = _sub_table(top, "can", _CAN_KEYS, bad)
    dbc = None
    if "dbc" in table:
        name = _schema.as_str(table["dbc"], where="[can] dbc", error=bad)
        dbc = Path(source).parent / name
    if "speed" not in table:
        return dbc, None
    sp = _schema.as_table(table["speed"], where="[can] speed", error=bad)
    _schema.check_keys(sp, _CAN_SPEED_KEYS, where="[can] speed", error=bad)
    for key in ("message", "signal"):
        if key not in sp:
            raise bad(f'[can] speed needs {key} = "..." (the DBC\'s {key} name)')
    message = _schema.as_str(sp["message"], where="[can] speed message", error=bad)
    signal = _schema.as_str(sp["signal"], where="[can] speed signal", error=bad)
    unit = _optional_str(sp, "unit", "[can] speed", bad)
    if unit is not None and unit not in SPEED_UNITS:
        raise bad(f"[can] speed unit {unit!r} must be one of {list(SPEED_UNITS)}")
    if dbc is None:
        raise bad('[can] speed needs [can] dbc = "file.dbc" to decode the CAN log with')
    try:
        db = load_dbc(dbc)
    except RecordingError as err:
        raise bad(f"[can] dbc: {err}") from err
    names = [m.name for m in db.messages]
    if message not in names:
        raise bad(
            f"[can] speed message {message!r} is not in DBC {dbc}"
            f"{_schema.suggestion(message, names)}; messages: {', '.join(names[:20])}"
        )
    signals = [s.name for s in db.get_message_by_name(message).signals]
    if signal not in signals:
        raise bad(
            f"[can] speed signal {signal!r} is not in message {message!r} of DBC {dbc}"
            f"{_schema.suggestion(signal, signals)}; signals: {', '.join(signals)}"
        )
    if unit is None:
        dbc_unit = db.get_message_by_name(message).get_signal_by_name(signal).unit or ""
        if dbc_unit not in SPEED_UNITS:
            raise bad(
                f"[can] speed signal {message}.{signal} is in {dbc_unit!r} in DBC {dbc}; "
                f"give unit = one of {list(SPEED_UNITS)}"
            )
    return dbc, CanSpeed(message, signal, unit)


def _csv_section(top: dict[str, Any], bad: Error) -> dict[str, Any]:
    table = _sub_table(top, "csv", _CSV_KEYS, bad)
    out: dict[str, Any] = {}
    if "time_column" in table:
        out["time_column"] = _schema.as_str(
            table["time_column"], where="[csv] time_column", error=bad
        )
    if "time_unit" in table:
        unit = _schema.as_str(table["time_unit"], where="[csv] time_unit", error=bad)
        if unit not in _TIME_UNITS:
            raise bad(f"[csv] time_unit {unit!r} must be one of {list(_TIME_UNITS)}")
        out["time_unit"] = unit
    if "time_origin_ns" in table:
        out["time_origin_ns"] = _schema.as_int(
            table["time_origin_ns"],
            where="[csv] time_origin_ns",
            error=bad,
            lo=-_schema.INT64_MAX - 1,
            hi=_schema.INT64_MAX,
        )
    if "imu" in table:
        imu = _schema.as_table(table["imu"], where="[csv.imu]", error=bad)
        leaves = FIELD_MAP[schemas.IMU]
        _schema.check_keys(imu, tuple(leaves), where="[csv.imu]", error=bad)
        out["imu"] = {
            name: list(
                _schema.as_str_list(
                    cols, where=f"[csv.imu] {name}", error=bad, length=len(leaves[name])
                )
            )
            for name, cols in imu.items()
        }
    return out


def quat_of_mount(rpy_deg: tuple[float, float, float]) -> NDArray[np.float64]:
    """Quaternion ``(x, y, z, w)`` of a mount given as roll/pitch/yaw [deg] (for tests/docs)."""
    r, p, y = np.radians(rpy_deg)
    return quat_from_rpy(r, p, y)


UNBOUNDED = 1e30
"""Range end of an engineering-unit channel without ``range`` [SI unit]: no saturation."""
_FOREIGN_KEYS = ("name", "unit", "scale", "offset", "range")
_SI_KINDS = {"m/s^2": "accelerometer", "m": "displacement", "Pa": "pressure"}
"""SI unit -> the calibration kind of a foreign channel in it (others: ``"foreign"``)."""


@dataclass(frozen=True)
class ForeignChannel:
    """``acc_fl = { name = "Accel FL", unit = "g", scale = 1.0, offset = 0.0 }``: a channel
    a foreign logger stores in engineering units; ``value * scale + offset`` is in ``unit``
    (None: the unit the file states)."""

    name: str
    """The channel's name in the file (the TDMS/MDF channel or CSV column)."""
    unit: str | None = None
    scale: float = 1.0
    offset: float = 0.0
    """Added after ``scale`` [unit]."""
    range_si: tuple[float, float] | None = None
    """Rated range in SI units (``range = [lo, hi]``), None: unbounded."""

    def identity(self, channel: str, unit: str) -> ChannelCalibration:
        """The identity calibration entry of the channel, which arrives in SI ``unit``."""
        lo, hi = self.range_si or (-UNBOUNDED, UNBOUNDED)
        return ChannelCalibration(
            channel, _SI_KINDS.get(unit, "foreign"), unit, 1.0, 0.0, lo, hi, lo, hi,
            model=f"channel map: {self.name}",
        )  # fmt: skip


def _analog_entries(raw: Any, bad: Error) -> tuple[dict[str, str], dict[str, ForeignChannel]]:
    """``[analog.channels]``: each entry a source name (volts) or an engineering-unit table."""
    table = _schema.as_table(raw, where="[analog.channels]", error=bad)
    names: dict[str, str] = {}
    foreign: dict[str, ForeignChannel] = {}
    for ch, entry in table.items():
        where = f"[analog.channels] {ch}"
        if not isinstance(entry, dict):
            names[ch] = _schema.as_str(entry, where=where, error=bad)
            continue
        _schema.check_keys(entry, _FOREIGN_KEYS, where=where, error=bad)
        if "name" not in entry:
            raise bad(f"{where} needs name = the channel's name in the file")
        unit = None
        if "unit" in entry:
            unit = _schema.as_str(entry["unit"], where=f"{where} unit", error=bad)
            if si_conversion(unit) is None:
                raise bad(
                    f"{where} unit {unit!r} is not a unit fieldkit converts to SI "
                    "(e.g. g, mm, bar, kPa, MPa, psi, deg, deg/s, km/h; see docs/formats.md)"
                )
        scale = _schema.as_float(entry.get("scale", 1.0), where=f"{where} scale", error=bad)
        offset = _schema.as_float(entry.get("offset", 0.0), where=f"{where} offset", error=bad)
        if scale == 0.0:
            raise bad(f"{where} scale must be non-zero")
        rng = None
        if "range" in entry:
            lo, hi = _schema.as_float_list(
                entry["range"], where=f"{where} range [lo, hi] (SI)", error=bad, length=2
            )
            if not lo < hi:
                raise bad(f"{where} range [{lo:g}, {hi:g}] must have lo < hi")
            rng = (lo, hi)
        src = _schema.as_str(entry["name"], where=f"{where} name", error=bad)
        names[ch] = src
        foreign[ch] = ForeignChannel(src, unit, scale, offset, rng)
    return names, foreign


IMU_SI_UNITS = {
    "linear_acceleration": "m/s^2",
    "angular_velocity": "rad/s",
    "magnetic_field": "T",
    "orientation": "",
}
"""``[imu] fields`` an IMU logged as channels of a group may give, with their SI units."""


def _imu_group(
    imu: dict[str, Any], bad: Error
) -> tuple[str | None, dict[str, tuple[str, ...]], dict[str, str]]:
    """``[imu] group``, ``fields`` and ``units``: an IMU logged as channels of a TDMS/MDF group."""
    group = _optional_str(imu, "group", "[imu]", bad)
    if group is None:
        for key in ("fields", "units"):
            if key in imu:
                raise bad(f"[imu] {key} needs [imu] group = the group holding the IMU channels")
        return None, {}, {}
    if "topic" in imu:
        raise bad("[imu] gives both topic and group; give one")
    if "fields" not in imu:
        raise bad(
            "[imu] group needs fields = { linear_acceleration = [x, y, z], "
            "angular_velocity = [x, y, z] } naming the group's channels"
        )
    raw = _schema.as_table(imu["fields"], where="[imu] fields", error=bad)
    _schema.check_keys(raw, tuple(IMU_SI_UNITS), where="[imu] fields", error=bad)
    for need in ("linear_acceleration", "angular_velocity"):
        if need not in raw:
            raise bad(f"[imu] fields needs {need} = [x, y, z] (channel names)")
    fields = {
        name: _schema.as_str_list(
            cols, where=f"[imu] fields {name}", error=bad, length=4 if name == "orientation" else 3
        )
        for name, cols in raw.items()
    }
    units = _schema.as_str_map(imu.get("units", {}), where="[imu] units", error=bad)
    _schema.check_keys(units, tuple(fields), where="[imu] units", error=bad)
    for name, unit in units.items():
        conv = si_conversion(unit)
        if conv is None or conv[0] != IMU_SI_UNITS[name]:
            raise bad(
                f"[imu] units {name} = {unit!r} is not a unit of {IMU_SI_UNITS[name] or '1'} "
                "fieldkit converts (e.g. g, m/s^2, deg/s, rad/s, uT, G)"
            )
    return group, {k: tuple(v) for k, v in fields.items()}, units
