"""What a recording holds, for ``fieldkit info``: streams, channels, units, rates, gaps,
clock offsets and metadata, and a starter channel map for a foreign file.

:func:`inspect_file` reads any file :func:`fieldkit.recording.open_recording` reads (and a
CSV of another logger, without a sidecar, as a table of columns) into a :class:`FileInfo`;
:meth:`FileInfo.text` is what ``fieldkit info`` prints. Gaps, duplicates and backward
steps come from the ingest time base (:func:`fieldkit.ingest.timebase.clean_stamps` and
:func:`~fieldkit.ingest.timebase.analyse`, the rules ingest applies), on the header stamps.
:func:`channel_map_template` writes the TOML a user completes for a foreign file (the
layout: ``docs/export.md``).
"""

from __future__ import annotations

import os
import re
import stat
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.errors import FieldkitError, RecordingError
from fieldkit.core.files import file_kind
from fieldkit.core.signals import CORNERS
from fieldkit.core.units import si_conversion
from fieldkit.ingest.timebase import analyse, clean_stamps
from fieldkit.recording import schemas
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.messages import UNITS as FIELD_UNITS
from fieldkit.recording.model import AnalogStream, Recording, Stream

CSV_TABLE = "csv table"
"""The pseudo-topic of a foreign CSV's columns (a CSV without a fieldkit sidecar)."""
OFFSET_QUANTILES = (0.05, 0.95)
"""The spread of log time minus header stamp is the range between these quantiles [-]."""
MAX_CSV_BYTES = 1024**3
"""Largest foreign CSV :func:`inspect_file` reads as a table [bytes]."""
TODO = "# TODO: "
"""Prefix of a template line the user must complete: remove it and replace each ``"?"``."""
PLACEHOLDER = '"?"'
"""What a TODO line holds where the user's value goes."""


@dataclass(frozen=True)
class FieldInfo:
    """One channel or field of a stream."""

    name: str
    dtype: str
    """numpy dtype of the values (``float32``, ``float64``, ``int64`` ...)."""
    width: int
    """Values per sample (1 for a scalar, 3 for a vector, 4 for a quaternion)."""
    unit: str
    """Unit as the file states it (volts ``V`` for a fieldkit DAQ channel; ``""``: none)."""


@dataclass(frozen=True)
class StreamInfo:
    """One stream (topic, TDMS/MDF group, CAN message, CSV table)."""

    topic: str
    msgtype: str
    n_samples: int
    rate_hz: float
    """Nominal rate from the median step of the header stamps [Hz] (0: fewer than 2)."""
    duration_s: float
    """First to last header stamp [s]."""
    fields: tuple[FieldInfo, ...]
    analog: bool
    """Samples of several channels taken together (a DAQ block, a TDMS/MDF group)."""
    n_gaps: int = 0
    longest_gap_s: float = 0.0
    """Longest missing stretch [s] (the step less one nominal period)."""
    gap_total_s: float = 0.0
    """Missing time over all gaps [s]."""
    n_duplicates: int = 0
    n_backward: int = 0
    offset_median_s: float = 0.0
    """Median of log time minus header stamp [s]."""
    offset_spread_s: float = 0.0
    """Range of log time minus header stamp between :data:`OFFSET_QUANTILES` [s]."""
    start_ns: int = 0
    """First header stamp [ns]."""


@dataclass(frozen=True)
class FileInfo:
    """What :func:`inspect_file` found in one file."""

    path: str
    format: str
    """``Recording.format`` (``"mcap"``, ``"tdms"`` ...), ``"csv"`` for a foreign CSV."""
    metadata: Mapping[str, Any]
    streams: tuple[StreamInfo, ...]
    calibration: tuple[tuple[str, str], ...] = ()
    """(channel, SI unit) of each entry of the file's calibration."""
    problems: tuple[str, ...] = ()
    truncated: str = ""
    """How and where the file ends early (``""``: complete)."""
    csv_columns: tuple[str, ...] = field(default=())
    """Column names of a foreign CSV (empty for other files)."""

    @property
    def foreign(self) -> bool:
        """Not written by fieldkit: no fieldkit run metadata and no calibration."""
        return "fieldkit_version" not in self.metadata and not self.calibration

    def text(self) -> str:
        """The report ``fieldkit info`` prints."""
        span = _span_s(self.streams)
        lines = [
            f"{self.path}: {self.format}, {len(self.streams)} stream"
            f"{'' if len(self.streams) == 1 else 's'}, {span:.3f} s"
            + ("" if self.foreign else f", fieldkit {self.metadata.get('fieldkit_version', '')}")
        ]
        lines.append("metadata:" if self.metadata else "metadata: none")
        lines.extend(f"  {k} = {_shown(v)}" for k, v in sorted(self.metadata.items()))
        if self.calibration:
            cal = ", ".join(f"{c} [{u}]" for c, u in self.calibration)
            lines.append(f"calibration: {len(self.calibration)} channels: {cal}")
        lines.append("streams:")
        for s in self.streams:
            lines.extend(_stream_lines(s))
        if self.truncated:
            lines.append(f"truncated: {self.truncated}")
        lines.extend(f"problem: {p}" for p in self.problems)
        return "\n".join(lines)


def _shown(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 200 else text[:197] + "..."


def _span_s(streams: Sequence[StreamInfo]) -> float:
    with_data = [s for s in streams if s.n_samples]
    if not with_data:
        return 0.0
    start = min(s.start_ns for s in with_data)
    end = max(s.start_ns + round(s.duration_s * 1e9) for s in with_data)
    return (end - start) * 1e-9


def _stream_lines(s: StreamInfo) -> list[str]:
    head = (
        f"  {s.topic}  {s.msgtype}  {s.n_samples} samples  {s.rate_hz:.3f} Hz  {s.duration_s:.3f} s"
    )
    kind = "channels" if s.analog else "fields"
    parts = [
        f"{f.name} {f.dtype}{'' if f.width == 1 else f' x{f.width}'} [{f.unit or '-'}]"
        for f in s.fields
    ]
    out = [head, f"    {kind}: {', '.join(parts) or 'none'}"]
    if s.n_gaps:
        out.append(
            f"    gaps: {s.n_gaps}, longest {s.longest_gap_s:.6f} s, total {s.gap_total_s:.6f} s"
        )
    else:
        out.append("    gaps: none")
    if s.n_duplicates or s.n_backward:
        out.append(f"    stamps: {s.n_duplicates} repeated, {s.n_backward} backward steps")
    out.append(
        f"    log - header time: median {s.offset_median_s:.6f} s, spread {s.offset_spread_s:.6f} s"
    )
    return out


# --- reading -----------------------------------------------------------------------------
def _check_path(p: Path) -> None:
    """Refuse what is neither a regular file nor a directory before any library opens it
    (a FIFO would block ``open``, a device never ends)."""
    try:
        st = os.stat(p)
    except OSError as err:
        raise RecordingError(f"{p}: cannot be read: {err.strerror or err}") from err
    if not (stat.S_ISREG(st.st_mode) or stat.S_ISDIR(st.st_mode)):
        raise RecordingError(
            f"{p}: is not a regular file (a {file_kind(st.st_mode)}); give a recording file"
        )


def inspect_file(
    path: str | Path,
    channel_map: ChannelMap | str | Path | None = None,
    *,
    max_decompressed: int | None = None,
) -> FileInfo:
    """Describe a recording: its streams, channels, units, rates, gaps and clock offsets.

    Parameters
    ----------
    path
        Any file :func:`fieldkit.recording.open_recording` reads, or a CSV of another
        logger (no sidecar; read as a table of columns).
    channel_map
        Applied before describing (as ingest would see the file); None: the file as it is.
    max_decompressed
        Decompression limit [bytes] passed to the reader.

    Raises
    ------
    RecordingError
        Naming the file: missing, not a regular file or ROS 2 bag folder, or unreadable.
    """
    from fieldkit.recording.reader import open_recording, sniff

    p = Path(path)
    _check_path(p)
    fmt = sniff(p)
    if (
        fmt == "csv"
        and channel_map is None
        and p.is_file()
        and not p.with_name(p.name + ".json").exists()
    ):
        return _inspect_foreign_csv(p)
    try:
        rec = open_recording(p, channel_map, max_decompressed=max_decompressed)
    except RecordingError:
        raise
    except FieldkitError as err:
        raise RecordingError(f"{p}: {err}") from err
    return describe(rec)


def describe(rec: Recording) -> FileInfo:
    """:class:`FileInfo` of a recording already read."""
    cal: tuple[tuple[str, str], ...] = ()
    if rec.calibration is not None:
        cal = tuple((c.channel, c.unit) for c in rec.calibration)
    truncated = ""
    if rec.truncated_at is not None:
        cut = rec.truncated_at
        truncated = f"readable up to byte {cut.byte_offset} ({cut.what})"
    return FileInfo(
        path=rec.source,
        format=rec.format,
        metadata=dict(rec.metadata),
        streams=tuple(_stream_info(s) for _, s in sorted(rec.streams.items())),
        calibration=cal,
        problems=tuple(str(q) for q in rec.problems),
        truncated=truncated,
    )


def _fields(s: Stream) -> tuple[FieldInfo, ...]:
    if isinstance(s, AnalogStream):
        # fieldkit's own DAQ stream states no units: its values are volts
        units: Mapping[str, str] = s.units
        return tuple(
            FieldInfo(ch, str(s.volts.dtype), 1, units.get(ch, "" if units else "V"))
            for ch in s.channels
        )
    known = FIELD_UNITS.get(s.msgtype, {})
    out = []
    for name, value in s.fields.items():
        v = np.asarray(value)
        width = int(np.prod(v.shape[1:])) if v.ndim > 1 else 1
        out.append(FieldInfo(name, str(v.dtype), width, s.units.get(name) or known.get(name, "")))
    return tuple(out)


def _stream_info(s: Stream) -> StreamInfo:
    stamp = np.asarray(s.stamp_ns, dtype=np.int64)
    log = np.asarray(s.log_time_ns, dtype=np.int64)
    fields = _fields(s)
    analog = isinstance(s, AnalogStream)
    n = int(stamp.size)
    if n == 0:
        return StreamInfo(s.topic, s.msgtype, 0, 0.0, 0.0, fields, analog)
    return _timing(s.topic, s.msgtype, stamp, log, fields, analog)


def _timing(
    topic: str,
    msgtype: str,
    stamp: NDArray[np.int64],
    log: NDArray[np.int64],
    fields: tuple[FieldInfo, ...],
    analog: bool,
) -> StreamInfo:
    diff = (log - stamp).astype(np.float64) * 1e-9
    lo, hi = np.quantile(diff, OFFSET_QUANTILES)
    clean = clean_stamps(stamp, drop_outliers=False)
    t = clean.t_ns
    info = StreamInfo(
        topic=topic,
        msgtype=msgtype,
        n_samples=int(stamp.size),
        rate_hz=0.0,
        duration_s=float(t[-1] - t[0]) * 1e-9,
        fields=fields,
        analog=analog,
        n_duplicates=clean.n_duplicates,
        n_backward=clean.n_backward,
        offset_median_s=float(np.median(diff)),
        offset_spread_s=float(hi - lo),
        start_ns=int(t[0]),
    )
    if t.size < 2:
        return info
    timing = analyse(topic, clean, int(t[0]))
    return replace(
        info,
        rate_hz=timing.rate_hz,
        n_gaps=len(timing.gaps),
        longest_gap_s=timing.longest_gap_s,
        gap_total_s=timing.gap_total_s,
    )


_BRACKET_UNIT = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")
_TIME_NAME = re.compile(r"^(t|time|timestamp|zeit|t_ns|time_ns|time_s|stamp)\b", re.IGNORECASE)
_TIME_UNITS_NS = {"s": 1e9, "ms": 1e6, "us": 1e3, "ns": 1.0}


def split_unit(column: str) -> tuple[str, str]:
    """``"Accel FL [g]"`` -> ``("Accel FL", "g")``; no unit in brackets: ``(column, "")``."""
    m = _BRACKET_UNIT.match(column)
    if m and m["name"]:
        return m["name"], m["unit"].strip()
    return column, ""


def time_column(columns: Sequence[str]) -> tuple[str, str] | None:
    """The time column of a foreign CSV and its unit (``s``, ``ms``, ``us``, ``ns``), guessed
    from the names; None when no name looks like time."""
    for col in columns:
        name, unit = split_unit(col)
        if _TIME_NAME.match(name.strip()):
            low = name.lower()
            if unit not in _TIME_UNITS_NS:
                unit = next((u for u in ("ns", "us", "ms") if low.endswith("_" + u)), "s")
            return col, unit
    return None


def _inspect_foreign_csv(p: Path) -> FileInfo:
    from fieldkit.recording.csv import read_table

    size = p.stat().st_size
    if size > MAX_CSV_BYTES:
        raise RecordingError(
            f"{p}: {size} bytes is more than the {MAX_CSV_BYTES} a CSV is described from; "
            "split it or convert it"
        )
    table = read_table(p)
    columns = [str(c) for c in table.columns]
    tcol = time_column(columns)
    fields = []
    for col in columns:
        _, unit = split_unit(col)
        fields.append(FieldInfo(col, str(table[col].dtype), 1, unit))
    n = len(table)
    problems: list[str] = []
    if tcol is None:
        problems.append(f"{p}: no column looks like time (t, time, timestamp ...); name it")
        info = StreamInfo(CSV_TABLE, "csv", n, 0.0, 0.0, tuple(fields), True)
    else:
        raw = np.asarray(table[tcol[0]].to_numpy(dtype=np.float64, na_value=np.nan))
        ok = np.isfinite(raw)
        t_ns = np.rint(raw[ok] * _TIME_UNITS_NS[tcol[1]]).astype(np.int64)
        if not ok.all():
            problems.append(f"{p}: {int((~ok).sum())} rows have no time in {tcol[0]!r}")
        info = (
            _timing(CSV_TABLE, "csv", t_ns, t_ns, tuple(fields), True)
            if t_ns.size
            else StreamInfo(CSV_TABLE, "csv", 0, 0.0, 0.0, tuple(fields), True)
        )
    return FileInfo(
        path=str(p),
        format="csv",
        metadata={},
        streams=(info,),
        problems=tuple(problems),
        csv_columns=tuple(columns),
    )


# --- the channel map template ------------------------------------------------------------
_CORNER_WORDS: Mapping[str, str] = {
    "fl": "fl",
    "fr": "fr",
    "rl": "rl",
    "rr": "rr",
    "lf": "fl",
    "rf": "fr",
    "lr": "rl",
    "frontleft": "fl",
    "frontright": "fr",
    "rearleft": "rl",
    "rearright": "rr",
    "leftfront": "fl",
    "rightfront": "fr",
    "leftrear": "rl",
    "rightrear": "rr",
}
_KIND_WORDS: Mapping[str, str] = {
    "acc": "acc",
    "accel": "acc",
    "acceleration": "acc",
    "accelerometer": "acc",
    "disp": "disp",
    "displacement": "disp",
    "stroke": "disp",
    "travel": "disp",
    "defl": "disp",
    "deflection": "disp",
    "lvdt": "disp",
    "press": "press",
    "pressure": "press",
    "pres": "press",
}
_KIND_UNITS: Mapping[str, str] = {
    "g": "acc",
    "m/s^2": "acc",
    "m/s2": "acc",
    "m/s\u00b2": "acc",
    "mm": "disp",
    "m": "disp",
    "cm": "disp",
    "bar": "press",
    "pa": "press",
    "kpa": "press",
    "mpa": "press",
    "psi": "press",
}
_KIND_WHAT = {
    "acc": "strut-top accelerometer",
    "disp": "strut displacement sensor",
    "press": "strut pressure sensor",
}
_CORNER_WHAT = {"fl": "front-left", "fr": "front-right", "rl": "rear-left", "rr": "rear-right"}
_NOT_SENSOR = frozenset({"vel", "velocity", "rate", "speed", "cmd", "command", "lift", "drop"})
"""Words that mark a derived or command channel, never a strut sensor."""
FIELDKIT_ANALOG = tuple(f"{k}_{c}" for k in ("acc", "disp", "press") for c in CORNERS)
"""The fieldkit analog channel names a template asks for."""


def _tokens(name: str) -> list[str]:
    words = [w for w in re.split(r"[^a-z0-9]+", name.lower()) if w]
    joined = ["".join(words[i : i + 2]) for i in range(len(words) - 1)]
    return words + joined


def guess_channel(name: str, unit: str = "") -> str | None:
    """The fieldkit analog channel a foreign channel probably is (``"Accel FL"`` [g] ->
    ``"acc_fl"``), from the corner and sensor words of its name and its unit; None when
    either cannot be told."""
    toks = _tokens(name)
    if _NOT_SENSOR & set(toks):
        return None
    corners = {_CORNER_WORDS[t] for t in toks if t in _CORNER_WORDS}
    kinds = {_KIND_WORDS[t] for t in toks if t in _KIND_WORDS}
    for t in toks:  # run-together names: "accfl", "pressrr"
        for word, kind in _KIND_WORDS.items():
            rest = t.removeprefix(word)
            if rest != t and rest in _CORNER_WORDS:
                kinds.add(kind)
                corners.add(_CORNER_WORDS[rest])
    by_unit = _KIND_UNITS.get(unit.strip().lower())
    if not kinds and by_unit:
        kinds = {by_unit}
    if len(corners) == 1 and len(kinds) == 1:
        return f"{kinds.pop()}_{corners.pop()}"
    return None


@cache
def unit_tables_supported() -> bool:
    """Whether the channel map takes a channel as ``{ name = ..., unit = ... }`` (a foreign
    channel in its own unit, converted to SI at read time) rather than only volts."""
    probe = {"analog": {"channels": {"acc_fl": {"name": "a", "unit": "g"}}}}
    try:
        ChannelMap.from_dict(probe, source="<probe>")
    except FieldkitError:
        return False
    return True


def _q(text: str) -> str:
    """A TOML basic string."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _own_name(name: str) -> str:
    """A channel map key for a channel kept by its own name (``"Strain 1 [um/m]"`` ->
    ``strain_1``)."""
    return re.sub(r"[^A-Za-z0-9_]+", "_", split_unit(name)[0]).strip("_") or "channel"


def _engineering(src: str, unit: str, target: str, what: str) -> str:
    """The entry of a channel stored in engineering units: guessed when fieldkit converts
    its unit to SI, a TODO asking for the unit otherwise."""
    if si_conversion(unit) is not None and unit:
        return (
            f"{target} = {{ name = {_q(src)}, unit = {_q(unit)} }}  # guessed from the name/unit "
            f"of {src!r}: {what}; check it"
        )
    return (
        f"{TODO}{target} = {{ name = {_q(src)}, unit = {PLACEHOLDER} }}  # {what}: the unit of "
        f"{src!r} ({unit!r} is not one fieldkit converts: g, m/s^2, mm, bar, kPa, ...)"
    )


def _channel_lines(
    names: Iterable[tuple[str, str]], volts: bool, where: str
) -> tuple[list[str], bool]:
    """``[analog.channels]`` lines for source channels (name, unit); and whether any line
    maps volts (which then need a calibration). ``volts``: the values are raw volts
    (fieldkit's DAQ, a logger whose channels are all in V); else each channel is an
    engineering-unit table ``{ name, unit }`` converted to SI by the channel map."""
    guesses: dict[str, list[tuple[str, str]]] = {}
    rest: list[tuple[str, str]] = []
    for name, unit in names:
        g = guess_channel(name, unit)
        if g is None:
            rest.append((name, unit))
        else:
            guesses.setdefault(g, []).append((name, unit))
    tables = not volts and unit_tables_supported()
    lines: list[str] = []
    any_volts = False
    for target in FIELDKIT_ANALOG:
        kind, corner = target.split("_")
        what = f"the {_CORNER_WHAT[corner]} {_KIND_WHAT[kind]}"
        found = guesses.get(target, [])
        if len(found) == 1 and tables:
            lines.append(_engineering(*found[0], target, what))
        elif len(found) == 1:
            any_volts = True
            lines.append(
                f"{target} = {_q(found[0][0])}  # guessed from the name/unit of "
                f"{found[0][0]!r}: {what}; check it"
            )
        else:
            hint = f" (candidates: {', '.join(repr(s) for s, _ in found)})" if found else ""
            any_volts = any_volts or not tables
            value = f"{{ name = {PLACEHOLDER}, unit = {PLACEHOLDER} }}" if tables else PLACEHOLDER
            lines.append(
                f"{TODO}{target} = {value}  # the {where} of {what}{hint}, or delete the line"
            )
    for name, unit in rest:
        value = f"{{ name = {_q(name)}, unit = {_q(unit)} }}" if tables else _q(name)
        lines.append(
            f"# {_own_name(name)} = {value}  # not recognised [{unit or 'no unit'}]: map it "
            "to a fieldkit name or keep it by its own name"
        )
    return lines, any_volts


def channel_map_template(info: FileInfo) -> str:
    """A starter channel map (TOML) for the file ``info`` describes.

    Guessed lines are active and say what to check; lines the user must complete start
    with :data:`TODO` and hold :data:`PLACEHOLDER` where the value goes; everything else is
    a comment. With every TODO line completed (or deleted) it loads with
    :meth:`fieldkit.recording.channelmap.ChannelMap.from_dict`.
    """
    streams = [s for s in info.streams if s.topic != CSV_TABLE]
    imus = [s for s in streams if s.msgtype == schemas.IMU]
    mags = [s for s in streams if s.msgtype == schemas.MAGNETIC_FIELD]
    speeds = [
        s
        for s in streams
        if s.msgtype == schemas.TWIST_STAMPED or re.search(r"speed|veloc", s.topic, re.I)
    ]
    cans = [s for s in streams if s.msgtype.startswith("dbc/") or s.topic.startswith("/can/")]
    analogs = [s for s in streams if s.analog]
    head = [
        f"# fieldkit channel map for {info.path} ({info.format}), from",
        "# `fieldkit info FILE --channel-map-template`. Check every guessed line; complete",
        f"# every line that starts with '{TODO.strip()}' (remove that mark, replace {PLACEHOLDER})",
        "# or delete it. Then: fieldkit ingest DIR --store STORE --channel-map THIS.toml",
        "version = 1  # the channel map format; keep 1",
        'time_base = "header"  # "header": the sensors\' stamps; "log": the logger\'s clock',
    ]
    body: list[str] = []
    # --- analog channels ---
    channel_lines: list[str] = []
    needs_cal = False
    if info.csv_columns:
        tcol = time_column(info.csv_columns)
        others = [c for c in info.csv_columns if tcol is None or c != tcol[0]]
        channel_lines, needs_cal = _channel_lines(
            ((c, split_unit(c)[1]) for c in others), False, "CSV column"
        )
        body += ["", "[csv]  # how the CSV's columns are read"]
        if tcol is None:
            body.append(f"{TODO}time_column = {PLACEHOLDER}  # the column holding the time")
            body.append('time_unit = "s"  # the time column\'s unit: s, ms, us or ns')
        else:
            body.append(f"time_column = {_q(tcol[0])}  # guessed time column; check it")
            body.append(f"time_unit = {_q(tcol[1])}  # its unit: s, ms, us or ns; check it")
        body.append(
            "time_origin_ns = 0  # added to the time [ns]: the run's start when the column "
            "counts from 0"
        )
        body += _csv_imu_lines(others)
        body += ["", "[analog.channels]  # fieldkit channel = CSV column", *channel_lines]
    elif analogs:
        first = analogs[0]
        body += ["", "[analog]  # the DAQ's channels"]
        if len(analogs) == 1:
            body.append(f"topic = {_q(first.topic)}  # the only analog group; check it")
        else:
            listed = ", ".join(s.topic for s in analogs)
            body.append(
                f"{TODO}topic = {PLACEHOLDER}  # the group holding the strut channels, one of: "
                f"{listed}"
            )
        pairs = [(f.name, f.unit) for s in analogs for f in s.fields]
        group_volts = all(f.unit == "V" for f in first.fields)
        channel_lines, needs_cal = _channel_lines(pairs, group_volts, "channel")
        body += ["", "[analog.channels]  # fieldkit channel = the file's channel", *channel_lines]
    if needs_cal and not info.calibration:
        head.append(
            f"{TODO}calibration = {PLACEHOLDER}  # the sensor set that turns these volts into "
            'SI ("table5"), or calibration_file = "cal.json" instead'
        )
    elif info.calibration:
        head.append("# calibration: the file carries its own")
    # --- IMU and magnetometer ---
    imu = ["", "[imu]  # the IMU (sensor_msgs/msg/Imu)"]
    if len(imus) == 1:
        imu.append(f"topic = {_q(imus[0].topic)}  # the only sensor_msgs/msg/Imu topic; check it")
    elif imus:
        listed = ", ".join(s.topic for s in imus)
        imu.append(f"{TODO}topic = {PLACEHOLDER}  # the IMU on the body, one of: {listed}")
    else:
        imu.append("# topic = ...  # no sensor_msgs/msg/Imu topic found in this file")
    imu.append(
        "mount_rpy_deg = [0.0, 0.0, 0.0]  # the IMU's axes in the body frame (x forward, "
        "y left, z up) as roll, pitch, yaw [deg]; fill in the mount"
    )
    imu.append(
        '# orientation = "estimate"  # estimate the orientation from accelerometer and gyro '
        "even where the file has quaternions"
    )
    body = [*imu, *body]
    if mags:
        if len(mags) == 1:
            body += ["", "[mag]", f"topic = {_q(mags[0].topic)}  # the magnetometer; check it"]
        else:
            listed = ", ".join(s.topic for s in mags)
            body += ["", "[mag]", f"{TODO}topic = {PLACEHOLDER}  # the magnetometer: {listed}"]
    # --- speed and CAN ---
    twist = [
        s for s in speeds if s.msgtype == schemas.TWIST_STAMPED and s.topic != "/vehicle/speed"
    ]
    if twist:
        body += ["", "[topics]  # contract topic = the file's topic"]
        body.append(
            f'"/vehicle/speed" = {_q(twist[0].topic)}  # ground speed '
            "(geometry_msgs/msg/TwistStamped); check it"
        )
        body += [f"# other speed candidate: {s.topic} ({s.msgtype})" for s in twist[1:]]
    other = [s for s in speeds if s not in twist and s.topic != "/vehicle/speed"]
    body += [f"# speed candidate: {s.topic} ({s.msgtype})" for s in other if s not in cans]
    if cans:
        body += ["", "# CAN messages in the file (decode ground speed with a DBC):"]
        for s in cans:
            sig = ", ".join(f"{f.name} [{f.unit or '-'}]" for f in s.fields)
            body.append(f"#   {s.topic} ({s.n_samples} frames, {s.rate_hz:.1f} Hz): {sig}")
        guess = _can_speed(cans)
        body += [
            "# [can]",
            '# dbc = "vehicle.dbc"  # the DBC that decodes the log, relative to this file',
            f"# speed = {guess}  # the ground speed signal",
        ]
    return "\n".join([*head, *body]) + "\n"


def _can_speed(cans: Sequence[StreamInfo]) -> str:
    for s in cans:
        for f in s.fields:
            if re.search(r"speed|veloc", f.name, re.I):
                msg = s.topic.removeprefix("/can/")
                return f"{{ message = {_q(msg)}, signal = {_q(f.name)}, unit = {_q(f.unit)} }}"
    return '{ message = "?", signal = "?", unit = "km/h" }'


_AXES = ("x", "y", "z")


def _csv_imu_lines(columns: Sequence[str]) -> list[str]:
    """``[csv.imu]`` lines: accelerometer and gyro columns guessed by name."""
    wanted = {
        "linear_acceleration": ("acc", "accel", "a"),
        "angular_velocity": ("gyro", "gyr", "rate", "omega", "w", "g"),
    }
    lines = ["", "[csv.imu]  # IMU columns (body frame after the mount): x, y, z"]
    for field_name, stems in wanted.items():
        found = []
        for axis in _AXES:
            match = [
                c
                for c in columns
                if any(
                    re.fullmatch(rf"(imu[_ ]?)?{s}[_ ]?{axis}", split_unit(c)[0].strip(), re.I)
                    for s in stems
                )
            ]
            found.append(match[0] if len(match) == 1 else None)
        if all(found):
            cols = ", ".join(_q(str(c)) for c in found)
            lines.append(f"{field_name} = [{cols}]  # guessed from the names; check them")
        else:
            lines.append(
                f"{TODO}{field_name} = [{PLACEHOLDER}, {PLACEHOLDER}, {PLACEHOLDER}]  # the "
                "x, y, z columns, or delete the line"
            )
    return lines
