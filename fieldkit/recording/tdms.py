"""NI TDMS files (LabVIEW, DIAdem, NI DAQ loggers) read and written with npTDMS.

Every TDMS group becomes one stream. A group of numeric channels is an
:class:`~fieldkit.recording.model.AnalogStream` whose topic is the group's name (``"/"``
prepended), whose channels are the group's channels with the values as stored (volts or
engineering units, as float32) and whose units come from each channel's ``unit_string`` or
``NI_UnitDescription`` property. A group's time [ns] comes from, in this order:

* an integer channel ``time_ns`` (what :func:`write_tdms` writes) [ns since the Unix epoch];
* a TDMS timestamp channel [absolute time];
* a numeric channel named ``time``, ``Time``, ``t``, ``timestamp`` (any case) in seconds, or
  in ms/us/ns by its unit, plus the group's or root's ``wf_start_time`` if given;
* the waveform properties of its first data channel: ``wf_start_time`` +
  ``wf_start_offset`` [s] + ``k * wf_increment`` [s].

A group with none of these is skipped with a :class:`ReadProblem` naming it. A fieldkit
TDMS carries the run metadata as root properties ``fieldkit.run.<key>``, the calibration JSON
as ``fieldkit.calibration``, and per group its topic, message type and sample period, so
:func:`read_tdms` of :func:`write_tdms` gives the same recording back. A file cut short keeps
the rows every channel of a group holds, with a :class:`Truncation`.
"""

from __future__ import annotations

import contextlib
import json
import logging
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.core.files import regular_file_size
from fieldkit.recording import codec
from fieldkit.recording.budget import OPTION, Budget
from fieldkit.recording.model import (
    RUN_PROPERTY,
    AnalogStream,
    MessageStream,
    ReadProblem,
    Recording,
    Stream,
    Truncation,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import Calibration

MAGIC = b"TDSm"
"""First bytes of a TDMS file (the lead-in tag of its first segment)."""
FORMAT = "fieldkit.tdms"
VERSION = 1
PREFIX = "fieldkit."
"""Prefix of the properties fieldkit writes."""
RUN_PREFIX = f"{RUN_PROPERTY}."
"""Root property prefix of the run metadata keys."""
SEGMENT_ROWS = 10_000
"""Rows of a stream per TDMS segment written (10 s of the 1 kHz DAQ), as a DAQ writes one
segment per acquired chunk: a file cut short keeps every segment before the cut."""
TIME_NS = "time_ns"
"""Channel of the header stamps a fieldkit TDMS writes [ns since the Unix epoch]."""
LOG_TIME_NS = "log_time_ns"
"""Channel of the log times a fieldkit TDMS writes [ns since the Unix epoch]."""
TIME_NAMES = frozenset({"time", "t", "timestamp", "time_s", "zeit", "times"})
"""Names (case-folded) of a foreign group's time channel."""
TIME_UNITS_NS = {"s": 1e9, "sec": 1e9, "ms": 1e6, "us": 1e3, "µs": 1e3, "ns": 1.0, "": 1e9}
"""Time channel unit -> nanoseconds per unit (no unit: seconds)."""
UNIT_PROPERTIES = ("unit_string", "NI_UnitDescription")
"""Channel properties that name a channel's unit, in order of preference."""
MAX_TIME_NS = 2.0**62
"""Largest time magnitude accepted [ns] (int64 holds it with room for an offset)."""


def _one_line(err: BaseException, limit: int = 160) -> str:
    """A library's error message on one line of at most ``limit`` characters."""
    text = " ".join(str(err).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _topic(group: str, props: dict[str, Any]) -> str:
    given = props.get(PREFIX + "topic")
    if isinstance(given, str) and given:
        return given
    return group if group.startswith("/") else "/" + group


def _group_name(topic: str) -> str:
    """TDMS group name of a topic: ``"/daq/analog"`` -> ``"daq_analog"``."""
    return topic.strip("/").replace("/", "_") or "root"


# --- writing -------------------------------------------------------------------------------


def write_tdms(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as a TDMS file (atomically): one group per stream.

    An analog stream's group holds ``time_ns`` and ``log_time_ns`` (int64 [ns]) and one
    float32 channel per DAQ channel with its ``unit_string`` (``"V"`` unless the stream
    states a unit) and the waveform properties ``wf_start_time``/``wf_increment`` [s] that
    NI tools plot against. A message stream's group holds its fields (vector fields as
    ``<field>.<i>``). The run metadata and calibration are root properties.
    """
    from nptdms import (  # type: ignore[import-untyped]
        ChannelObject,
        GroupObject,
        RootObject,
        TdmsWriter,
    )

    root_props: dict[str, Any] = {
        PREFIX + "format": FORMAT,
        PREFIX + "version": VERSION,
    }
    for key, text in encode_metadata(rec.metadata).items():
        root_props[RUN_PREFIX + key] = text
    if rec.calibration is not None:
        root_props[PREFIX + "calibration"] = rec.calibration.to_json()
    root_props[PREFIX + "topics"] = json.dumps(list(rec.streams))
    target = Path(path)
    used: set[str] = set()
    with atomic_path(target, durable=False, mode=NEW_FILE_MODE) as tmp, TdmsWriter(str(tmp)) as w:
        w.write_segment([RootObject(root_props)])
        for topic, stream in rec.streams.items():
            name = _group_name(topic)
            while name in used:
                name += "_"
            used.add(name)
            stamps = np.ascontiguousarray(stream.stamp_ns, dtype=np.int64)
            logs = np.ascontiguousarray(stream.log_time_ns, dtype=np.int64)
            props: dict[str, Any] = {
                PREFIX + "topic": topic,
                PREFIX + "msgtype": stream.msgtype,
                PREFIX + "frame_id": stream.frame_id,
            }
            objects: list[Any] = []
            if isinstance(stream, AnalogStream):
                sizes = np.diff(np.append(stream.block_starts, len(stream)))
                props[PREFIX + "kind"] = "analog"
                props[PREFIX + "sample_period_ns"] = int(stream.sample_period_ns)
                props[PREFIX + "block_size"] = int(sizes.max()) if len(sizes) else 0
                wf: dict[str, Any] = {"wf_increment": stream.sample_period_ns * 1e-9}
                if len(stamps):
                    wf["wf_start_time"] = np.datetime64(int(stamps[0]), "ns").astype("<M8[us]")
                    wf["wf_start_offset"] = 0.0
                for j, ch in enumerate(stream.channels):
                    unit = stream.units.get(ch, "V" if not stream.units else "")
                    values = np.ascontiguousarray(stream.volts[:, j], dtype=np.float32)
                    objects.append(ChannelObject(name, ch, values, {"unit_string": unit, **wf}))
            else:
                props[PREFIX + "kind"] = "messages"
                layout: dict[str, Any] = {}
                for field_name, value in stream.fields.items():
                    v = np.asarray(value)
                    cols = (
                        [field_name]
                        if v.ndim == 1
                        else [f"{field_name}.{i}" for i in range(v.shape[1])]
                    )
                    layout[field_name] = {"columns": cols, "dtype": v.dtype.str, "ndim": v.ndim}
                    v2 = v.reshape(len(v), int(np.prod(v.shape[1:])))
                    unit = stream.units.get(field_name, "")
                    for i, col in enumerate(cols):
                        data = np.ascontiguousarray(v2[:, i])
                        if data.dtype == np.bool_:
                            data = data.astype(np.uint8)
                        objects.append(ChannelObject(name, col, data, {"unit_string": unit}))
                props[PREFIX + "fields"] = json.dumps(layout, sort_keys=True)
                props[PREFIX + "units"] = json.dumps(stream.units, sort_keys=True)
            time_props = {"unit_string": "ns"}
            head = [
                GroupObject(name, props),
                ChannelObject(name, TIME_NS, stamps, time_props),
                ChannelObject(name, LOG_TIME_NS, logs, time_props),
            ]
            channels = head[1:] + objects
            for lo in range(0, max(len(stamps), 1), SEGMENT_ROWS):
                rows = slice(lo, lo + SEGMENT_ROWS)
                first = lo == 0  # properties once, in the stream's first segment
                w.write_segment(
                    ([head[0]] if first else [])
                    + [
                        ChannelObject(
                            c.group, c.channel, c.data[rows], c.properties if first else {}
                        )
                        for c in channels
                    ]
                )


# --- reading -------------------------------------------------------------------------------


class _Capture(logging.Handler):
    """Collects npTDMS's log records (it reports damage as warnings) while it reads."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno >= logging.WARNING:
            self.messages.append(record.getMessage())


@contextlib.contextmanager
def _quiet_nptdms() -> Iterator[_Capture]:
    """Keep npTDMS's console handler silent and capture its warnings instead."""
    from nptdms.log import log_manager  # type: ignore[import-untyped]

    capture = _Capture()
    parent = logging.getLogger("nptdms")
    handler = log_manager.console_handler
    level = handler.level
    handler.setLevel(logging.CRITICAL + 1)
    parent.addHandler(capture)
    try:
        yield capture
    finally:
        parent.removeHandler(capture)
        handler.setLevel(level)


def read_tdms(path: str | Path, *, max_decompressed: int | None = None) -> Recording:
    """Read a TDMS file (read-only) into a :class:`Recording` (see the module docstring).

    Parameters
    ----------
    path
        The ``.tdms`` file (a ``.tdms_index`` beside it is not needed).
    max_decompressed
        Limit on the total size of the channel data read [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the file's size.

    Raises
    ------
    RecordingError
        Naming the file, when it is no readable TDMS, holds no readable group, or its data
        would exceed the limit.
    """
    from nptdms import TdmsFile

    p = Path(path)
    source = str(path)
    size = regular_file_size(p, what="a TDMS file", error=RecordingError)
    budget = Budget.for_file(source, size, max_decompressed)
    problems: list[ReadProblem] = []
    truncated: Truncation | None = None
    groups: list[tuple[str, dict[str, Any], list[tuple[str, dict[str, Any], Any]]]] = []
    with _quiet_nptdms() as capture:
        try:
            with TdmsFile.open(str(p), raw_timestamps=True) as f:
                root_props = dict(f.properties)
                declared = 0
                for g in f.groups():
                    for c in g.channels():
                        declared += len(c) * _itemsize(c)
                if declared > budget.limit:
                    raise RecordingError(
                        f"{source}: the channels declare {declared} bytes of data, more than "
                        f"the limit of {budget.limit} bytes; raise it with {OPTION}"
                    )
                for g in f.groups():
                    chans = [(c.name, dict(c.properties), c[:]) for c in g.channels()]
                    groups.append((g.name, dict(g.properties), chans))
                cut_at = _cut_segment(f, size)
        except RecordingError:
            raise
        except Exception as err:  # npTDMS raises anything on damaged metadata
            raise RecordingError(
                f"{source}: not a readable TDMS file ({type(err).__name__}: {_one_line(err)}); "
                "check that it is complete and written by a TDMS logger"
            ) from err
    damaged = [m for m in capture.messages if m]
    if cut_at is not None or damaged:
        where = cut_at if cut_at is not None else size
        what = damaged[0] if damaged else "the last segment is cut short"
        truncated = Truncation(
            byte_offset=where,
            log_time_ns=None,
            what=f"cut short inside the segment at byte {where} ({what}); "
            "the rows every channel of a group holds are kept",
        )
    streams: dict[str, Stream] = {}
    for name, props, chans in groups:
        topic = _topic(name, props)
        try:
            stream = _group_stream(topic, name, props, root_props, chans, source, problems)
        except _Skip as skip:
            problems.append(ReadProblem(source, topic, str(skip)))
            continue
        if stream is None:
            continue
        streams[topic] = stream
        problems.extend(codec.check_stamps(stream, source))
    if not streams:
        why = "; ".join(p.what for p in problems) or "it holds no channel groups"
        cut = f" (cut short at byte {truncated.byte_offset})" if truncated is not None else ""
        raise RecordingError(f"{source}: no readable TDMS group{cut}: {why}")
    gone = _missing_topics(root_props, streams, problems)
    if gone and truncated is None:  # a cut at a segment boundary leaves whole groups out
        truncated = Truncation(
            size, None, f"the file ends before the groups of {gone[:4]}: cut short"
        )
    if truncated is not None:
        lasts = [int(s.log_time_ns[-1]) for s in streams.values() if len(s)]
        truncated = Truncation(truncated.byte_offset, max(lasts) if lasts else None, truncated.what)
    metadata, calibration = _fieldkit_root(root_props, source, problems)
    return Recording(
        metadata=metadata,
        calibration=calibration,
        streams=streams,
        source=source,
        format="tdms",
        problems=problems,
        truncated_at=truncated,
    )


def _missing_topics(
    root: dict[str, Any], streams: dict[str, Stream], problems: list[ReadProblem]
) -> list[str]:
    """The topics a fieldkit TDMS lists in ``fieldkit.topics`` that it does not hold."""
    try:
        listed = json.loads(str(root.get(PREFIX + "topics", "[]")))
    except (ValueError, RecursionError):
        return []
    if not isinstance(listed, list):
        return []
    skipped = {q.topic for q in problems}
    return [str(t) for t in listed if str(t) not in streams and str(t) not in skipped]


def _itemsize(channel: Any) -> int:
    dtype = getattr(channel, "dtype", None)
    try:
        return max(int(np.dtype(dtype).itemsize), 1)
    except TypeError:
        return 16  # timestamps (16 bytes in the file) and strings: a generous bound


def _cut_segment(f: Any, size: int) -> int | None:
    """Byte offset where the file's readable segments end when the last segment is cut
    short or bytes follow the last complete one (a cut lead-in), else None."""
    segments = getattr(getattr(f, "_reader", None), "_segments", None) or []
    if not segments:
        return 0 if size else None
    last = segments[-1]
    if getattr(last, "segment_incomplete", False):
        return int(last.position)
    end = int(getattr(last, "next_segment_pos", size))
    return end if end < size else None


class _Skip(Exception):
    """A group that cannot become a stream (the message says why)."""


def _unit(props: dict[str, Any]) -> str:
    for key in UNIT_PROPERTIES:
        value = props.get(key)
        if isinstance(value, str) and value:
            return value.strip()
    return ""


TDMS_EPOCH_S = 2_082_844_800
"""Seconds from the TDMS epoch (1904-01-01T00:00:00Z) to the Unix epoch."""


def _timestamp_ns(seconds: Any, fractions: Any) -> NDArray[np.int64]:
    """TDMS timestamps (whole seconds since 1904 and 2**-64 s fractions) as ns since the Unix
    epoch, rounded to the nearest nanosecond (npTDMS's own conversion truncates)."""
    sec = np.asarray(seconds, dtype=np.int64) - TDMS_EPOCH_S
    frac_ns = np.rint(np.asarray(fractions, dtype=np.uint64).astype(np.float64) * (1e9 / 2**64))
    # more than 126 years from 1970 is no logger's clock (and int64 ns holds all within)
    if np.any(np.abs(sec) > 4e9):
        raise OverflowError("a timestamp lies outside the years int64 nanoseconds can hold")
    return sec * 1_000_000_000 + frac_ns.astype(np.int64)


def _as_ns(ts: Any) -> int | None:
    """A TDMS timestamp property as ns since the Unix epoch (None if it is no timestamp)."""
    try:
        if hasattr(ts, "second_fractions"):
            return int(_timestamp_ns(ts.seconds, ts.second_fractions))
        if isinstance(ts, np.datetime64):
            return int(ts.astype("<M8[ns]").astype(np.int64))
    except (OverflowError, ValueError, TypeError):
        return None
    return None


def _seconds_to_ns(t: NDArray[Any], scale: float, origin_ns: int, what: str) -> NDArray[np.int64]:
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.rint(np.asarray(t, dtype=np.float64) * scale)
    if not (np.isfinite(scaled) & (np.abs(scaled) < MAX_TIME_NS)).all():
        raise _Skip(f"{what} holds empty, infinite or out-of-range times; the group is skipped")
    if abs(origin_ns) >= MAX_TIME_NS:
        raise _Skip(f"{what}: its start time is out of range; the group is skipped")
    return scaled.astype(np.int64) + np.int64(origin_ns)


def _numeric(values: Any) -> bool:
    return isinstance(values, np.ndarray) and values.dtype.kind in "biuf" and values.ndim == 1


def _group_stream(
    topic: str,
    name: str,
    props: dict[str, Any],
    root_props: dict[str, Any],
    chans: list[tuple[str, dict[str, Any], Any]],
    source: str,
    problems: list[ReadProblem],
) -> Stream | None:
    """One group as a stream (None for an empty group); raises :class:`_Skip`."""
    if not chans:
        return None
    by_name = {c: (cp, v) for c, cp, v in chans}
    kind = props.get(PREFIX + "kind")
    if kind in ("analog", "messages") and TIME_NS in by_name:
        return _fieldkit_group(topic, kind, props, by_name, source, problems)
    stamps, data = _foreign_time(name, props, root_props, chans)
    columns: list[tuple[str, str, NDArray[Any]]] = []
    for cname, cprops, values in data:
        if not _numeric(values):
            problems.append(
                ReadProblem(source, topic, f"channel {cname!r} is not numeric; it is skipped")
            )
            continue
        columns.append((cname, _unit(cprops), values))
    if not columns:
        raise _Skip(f"group {name!r} holds no numeric data channel besides its time")
    n = min([len(stamps)] + [len(v) for _, _, v in columns])
    longest = max([len(stamps)] + [len(v) for _, _, v in columns])
    if n != longest:
        problems.append(
            ReadProblem(
                source,
                topic,
                f"the channels of group {name!r} hold {n} to {longest} values; "
                f"the first {n} rows are kept",
            )
        )
    t = np.ascontiguousarray(stamps[:n], dtype=np.int64)
    volts = np.empty((n, len(columns)), dtype=np.float32)
    with np.errstate(invalid="ignore", over="ignore"):
        for j, (_, _, v) in enumerate(columns):
            volts[:, j] = v[:n]
    period = int(np.median(np.diff(t))) if n > 1 else 0
    return AnalogStream(
        topic=topic,
        channels=tuple(c for c, _, _ in columns),
        sample_period_ns=period,
        stamp_ns=t,
        log_time_ns=t.copy(),
        volts=volts,
        block_starts=np.zeros(1 if n else 0, dtype=np.int64),
        units={c: u for c, u, _ in columns if u},
    )


def _foreign_time(
    name: str,
    props: dict[str, Any],
    root_props: dict[str, Any],
    chans: list[tuple[str, dict[str, Any], Any]],
) -> tuple[NDArray[np.int64], list[tuple[str, dict[str, Any], Any]]]:
    """The group's time [ns] and its other channels; raises :class:`_Skip` for a group
    without time."""
    origin = _as_ns(props.get("wf_start_time"))
    if origin is None:
        origin = _as_ns(root_props.get("wf_start_time"))
    if origin is None:  # a relative time beside waveform channels: their start time
        starts = (_as_ns(cp.get("wf_start_time")) for _, cp, _ in chans)
        origin = next((t for t in starts if t is not None), 0)
    for i, (cname, cprops, values) in enumerate(chans):
        rest = chans[:i] + chans[i + 1 :]
        if hasattr(values, "second_fractions"):  # a TDMS timestamp channel
            try:
                t = _timestamp_ns(values.seconds, values.second_fractions)
            except (OverflowError, ValueError, TypeError) as err:
                raise _Skip(f"timestamp channel {cname!r} is unreadable: {_one_line(err)}") from err
            return t, rest
        base = cname.split("[", 1)[0].strip().casefold()
        if base in TIME_NAMES and _numeric(values):
            unit = _unit(cprops)
            if "[" in cname and not unit:
                unit = cname.split("[", 1)[1].rstrip("] ").strip()
            scale = TIME_UNITS_NS.get(unit)
            if scale is None:
                continue
            return _seconds_to_ns(values, scale, origin, f"time channel {cname!r}"), rest
    for _, cprops, values in chans:
        inc = cprops.get("wf_increment")
        start = _as_ns(cprops.get("wf_start_time"))
        if isinstance(inc, int | float) and not isinstance(inc, bool) and start is not None:
            offset = cprops.get("wf_start_offset", 0.0)
            offset = float(offset) if isinstance(offset, int | float) else 0.0
            if not (np.isfinite(inc) and inc > 0 and np.isfinite(offset)):
                raise _Skip(f"group {name!r}: wf_increment {inc!r} s is not a positive number")
            k = np.arange(len(values), dtype=np.float64)
            t = _seconds_to_ns(offset + k * float(inc), 1e9, start, f"group {name!r}")
            return t, chans
    raise _Skip(
        f"group {name!r} has no time channel (one named time, t or timestamp, or a TDMS "
        "timestamp channel) nor waveform properties (wf_start_time, wf_increment); it is "
        "skipped: add a time channel to the logger's configuration"
    )


def _fieldkit_group(
    topic: str,
    kind: str,
    props: dict[str, Any],
    by_name: dict[str, tuple[dict[str, Any], Any]],
    source: str,
    problems: list[ReadProblem],
) -> Stream:
    """A group :func:`write_tdms` wrote, with its properties checked."""
    stamps = np.asarray(by_name[TIME_NS][1])
    logs = np.asarray(by_name.get(LOG_TIME_NS, by_name[TIME_NS])[1])
    if stamps.dtype.kind not in "iu" or logs.dtype.kind not in "iu":
        raise _Skip(f"channels {TIME_NS!r}/{LOG_TIME_NS!r} are not integer nanoseconds")
    data = {c: v for c, (_, v) in by_name.items() if c not in (TIME_NS, LOG_TIME_NS)}
    lengths = [len(stamps), len(logs)] + [len(v) for v in data.values()]
    n = min(lengths)
    if n != max(lengths):
        problems.append(
            ReadProblem(
                source,
                topic,
                f"channels hold {n} to {max(lengths)} values; the first {n} rows are kept",
            )
        )
    t = stamps[:n].astype(np.int64)
    lt = logs[:n].astype(np.int64)
    msgtype = props.get(PREFIX + "msgtype")
    frame = props.get(PREFIX + "frame_id", "")
    frame = frame if isinstance(frame, str) else ""
    if kind == "analog":
        period = props.get(PREFIX + "sample_period_ns")
        block = props.get(PREFIX + "block_size", 0)
        if not isinstance(period, int) or not 0 <= period <= 10**10:
            raise _Skip(f"group property {PREFIX}sample_period_ns {period!r} is not 0..1e10 ns")
        if not isinstance(block, int) or not 0 <= block <= 10**7:
            raise _Skip(f"group property {PREFIX}block_size {block!r} is not 0..1e7")
        names = tuple(data)
        volts = np.empty((n, len(names)), dtype=np.float32)
        for j, c in enumerate(names):
            if not _numeric(data[c]):
                raise _Skip(f"channel {c!r} is not numeric")
            volts[:, j] = data[c][:n]
        units = {c: _unit(by_name[c][0]) for c in names if _unit(by_name[c][0])}
        return AnalogStream(
            topic=topic,
            channels=names,
            sample_period_ns=period,
            stamp_ns=t,
            log_time_ns=lt,
            volts=volts,
            block_starts=np.arange(0, n, block or 1, dtype=np.int64),
            frame_id=frame,
            msgtype=msgtype if isinstance(msgtype, str) else "fieldkit_msgs/msg/AnalogBlock",
            units=units,
        )
    try:
        layout = json.loads(str(props.get(PREFIX + "fields", "{}")))
        units_raw = json.loads(str(props.get(PREFIX + "units", "{}")))
    except (ValueError, RecursionError) as err:
        raise _Skip(f"group property {PREFIX}fields is not JSON: {_one_line(err)}") from err
    if not isinstance(layout, dict) or not isinstance(units_raw, dict):
        raise _Skip(f"group property {PREFIX}fields is not a JSON object")
    fields: dict[str, NDArray[Any]] = {}
    for fname, spec in layout.items():
        try:
            cols = [str(c) for c in spec["columns"]]
            dtype = np.dtype(str(spec["dtype"]))
            ndim = int(spec["ndim"])
            if dtype.kind not in "biuf" or dtype.itemsize > 8 or ndim not in (1, 2):
                raise ValueError(spec)
            parts = [np.asarray(data[c][:n]) for c in cols]
        except (KeyError, TypeError, ValueError) as err:
            raise _Skip(f"field {fname!r} does not match its channels ({err})") from err
        stacked = np.stack(parts, axis=1).astype(dtype) if parts else np.zeros((n, 0), dtype)
        fields[str(fname)] = stacked[:, 0] if ndim == 1 else stacked
    return MessageStream(
        topic=topic,
        msgtype=msgtype if isinstance(msgtype, str) else "",
        log_time_ns=lt,
        stamp_ns=t,
        fields=fields,
        frame_id=frame,
        units={str(k): str(v) for k, v in units_raw.items()},
    )


def _fieldkit_root(
    root: dict[str, Any], source: str, problems: list[ReadProblem]
) -> tuple[dict[str, Any], Calibration | None]:
    """Run metadata and calibration from a fieldkit TDMS's root properties."""
    raw = {k[len(RUN_PREFIX) :]: v for k, v in root.items() if k.startswith(RUN_PREFIX)}
    raw = {k: v if isinstance(v, str) else str(v) for k, v in raw.items()}
    try:
        metadata = decode_metadata(raw, source=source)
    except RecordingError as err:
        problems.append(ReadProblem(source, "", f"the run metadata is unusable: {err}"))
        metadata = {}
    calibration = None
    text = root.get(PREFIX + "calibration")
    if isinstance(text, str) and text:
        try:
            calibration = Calibration.from_json(text, source=source)
        except (CalibrationError, ValueError, TypeError, RecursionError) as err:
            problems.append(
                ReadProblem(source, "", f"the calibration is unusable: {_one_line(err)}")
            )
    return dict(metadata), calibration
