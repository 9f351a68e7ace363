"""Channel maps: how a foreign recording's topics and columns become fieldkit's channels.

A channel map is a small TOML file (example: ``recordings/channelmap.example.toml``)::

    version = 1
    time_base = "header"            # "header": message stamps; "log": the logger's clock

    [imu]                           # sensor_msgs/msg/Imu on any topic ...
    topic = "/sensors/imu/data"
    mount_rpy_deg = [180.0, 0.0, 90.0]   # ... mounted in any orientation (or mount_matrix)

    [mag]
    topic = "/sensors/imu/mag"      # sensor_msgs/msg/MagneticField, same mount as the IMU

    [topics]                        # contract topic = source topic (renames)
    "/vehicle/speed" = "/can/speed"

    [analog]                        # fieldkit channel = source channel
    topic = "/logger/analog"        # a fieldkit_msgs/msg/AnalogBlock topic (omit for CSV)
    channels = { acc_fl = "AI0", acc_fr = "AI1" }

    calibration = "table5"          # a sensor-set preset, or calibration_file = "cal.json"

    [csv]                           # only for CSV files without a fieldkit sidecar
    time_column = "time"
    time_unit = "s"                 # s, ms, us or ns
    time_origin_ns = 0              # added to the time column
    imu = { linear_acceleration = ["ax", "ay", "az"], angular_velocity = ["gx", "gy", "gz"],
            orientation = ["qx", "qy", "qz", "qw"] }

The mount is the orientation of the IMU's axes in the body frame (x forward, y left, z up):
``mount_rpy_deg = [roll, pitch, yaw]`` means ``R_body_imu = Rz(yaw) Ry(pitch) Rx(roll)``;
``mount_matrix`` gives ``R_body_imu`` itself (rows: body axes), so ``v_body = R v_imu``.
Vectors (acceleration, rates, field) are rotated into the body frame and the orientation
becomes the body's: ``q_world_body = q_world_imu * conj(q_body_imu)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core import schema as _schema
from fieldkit.core.errors import FieldkitError, RecordingError
from fieldkit.core.files import read_bounded_bytes
from fieldkit.core.schema import Error, load_toml
from fieldkit.recording import schemas
from fieldkit.recording.csv import numbers, read_table
from fieldkit.recording.messages import FIELD_MAP
from fieldkit.recording.model import AnalogStream, MessageStream, Recording, Stream
from fieldkit.sensors.calibration import Calibration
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
)
"""Keys of a channel map's top level."""
_IMU_KEYS = ("topic", "mount_rpy_deg", "mount_matrix")
_CSV_KEYS = ("time_column", "time_unit", "time_origin_ns", "imu")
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
    topics: dict[str, str] = field(default_factory=dict)
    """Contract topic -> source topic."""
    analog_topic: str | None = None
    analog_channels: dict[str, str] = field(default_factory=dict)
    """fieldkit channel -> source channel (block channel name or CSV column)."""
    calibration: Calibration | None = None
    csv: dict[str, Any] = field(default_factory=dict)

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
        mount = _mount(imu, bad)
        mag = _sub_table(top, "mag", ("topic",), bad)
        mag_topic = _optional_str(mag, "topic", "[mag]", bad)
        topics = _schema.as_str_map(top.get("topics", {}), where="[topics]", error=bad)
        analog = _sub_table(top, "analog", ("topic", "channels"), bad)
        analog_topic = _optional_str(analog, "topic", "[analog]", bad)
        channels = _schema.as_str_map(
            analog.get("channels", {}), where="[analog.channels]", error=bad
        )
        csv = _csv_section(top, bad)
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
            topics=topics,
            analog_topic=analog_topic,
            analog_channels=channels,
            calibration=calibration,
            csv=csv,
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
            streams=streams,
            calibration=rec.calibration if rec.calibration is not None else self.calibration,
        )

    def _analog(self, a: AnalogStream, where: str) -> AnalogStream:
        if not self.analog_channels:
            return replace(a, topic="/daq/analog")
        missing = [src for src in self.analog_channels.values() if src not in a.channels]
        if missing:
            raise RecordingError(
                f"{where}: analog channels {missing} are not in {a.topic!r}; "
                f"it has {list(a.channels)}"
            )
        idx = [a.channels.index(src) for src in self.analog_channels.values()]
        return replace(
            a,
            topic="/daq/analog",
            channels=tuple(self.analog_channels),
            volts=np.ascontiguousarray(a.volts[:, idx]),
        )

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
        return Recording({}, self.calibration, streams, source=source, format="csv")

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
