"""ASAM MDF files (MDF4 ``.mf4`` and MDF3 ``.mdf``: Vector, ETAS, IPEtronik loggers) via asammdf.

Every channel group with a master (time) channel becomes an
:class:`~fieldkit.recording.model.AnalogStream`: topic = the group's acquisition name
(``"/"`` prepended; ``"/group<N>"`` for a group without one), channels = its channels with
their conversions applied (physical values as float32), units = the channels' units. Times
[ns] are the master channel [s] plus the file's start time (``header.start_time``; a start
time without a time zone is taken as UTC). A group without a master channel is skipped with
a :class:`ReadProblem` naming it; a file with no readable group is an error.

CAN bus logging (ASAM MDF4 bus logging, ``CAN_DataFrame`` groups) is decoded with a DBC by
asammdf's ``extract_bus_logging`` into one :class:`MessageStream` ``/can/<Message>`` per
message (signals as float64 with the DBC's units); without a DBC the frames are one stream
``/can/frames``. A DBC that matches no logged frame is an error naming both files.

:func:`write_mdf4` writes a recording as MDF4 with units; the run metadata, the calibration
and each stream's layout ride in an embedded attachment ``fieldkit.json`` (the run metadata
also in the header comment, where asammdf's GUI shows it), so a fieldkit MDF4 reads back with
its metadata and exact nanosecond stamps (int64 channels ``time_ns``/``log_time_ns``).
asammdf writes its blocks after the data, so a file cut short has lost its channel
directory: it is refused with a one-line error naming the file.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import gc
import io
import json
import logging
import sys
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.core.files import read_bounded_bytes, regular_file_size
from fieldkit.recording import codec
from fieldkit.recording.budget import OPTION, Budget
from fieldkit.recording.model import (
    RUN_PROPERTY,
    AnalogStream,
    MessageStream,
    ReadProblem,
    Recording,
    Stream,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import Calibration

MAGIC = b"MDF     "
"""First 8 bytes of an MDF file (the identification block); the version follows."""
FORMAT = "fieldkit.mf4"
VERSION = 1
ATTACHMENT = "fieldkit.json"
"""Name of the embedded attachment holding a fieldkit MDF4's metadata and layout."""
ATTACHMENT_MAX_BYTES = 64 * 1024**2
"""Largest ``fieldkit.json`` attachment read [bytes]; one holds names and a calibration."""
DBC_MAX_BYTES = 32 * 1024**2
"""Largest DBC file read [bytes]."""
TIME_NS = "time_ns"
LOG_TIME_NS = "log_time_ns"
MAX_TIME_NS = 2.0**62
"""Largest time magnitude accepted [ns]."""
_LOGGERS = ("asammdf", "canmatrix", "cantools")


def _one_line(err: BaseException, limit: int = 160) -> str:
    """A library's error message on one line of at most ``limit`` characters."""
    text = " ".join(str(err).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def mdf_version(head: bytes) -> str:
    """``"mdf4"`` or ``"mdf3"`` from a file's first 16 bytes (``MDF     4.10    ``)."""
    text = head[8:16].decode("ascii", "replace").strip()
    return "mdf4" if text[:1] >= "4" else "mdf3"


class _Capture(logging.Handler):
    """Collects asammdf's log lines (it reports some damage only there)."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage().splitlines()[0][:200] if record.msg else "")


@contextlib.contextmanager
def _quiet() -> Iterator[_Capture]:
    """Keep asammdf's log lines, warnings and ``__del__`` noise out of the user's output;
    its warnings and errors are captured instead."""
    capture = _Capture()
    saved = []
    handlers = []
    for name in _LOGGERS:
        logger = logging.getLogger(name)
        saved.append((logger, logger.level, logger.propagate))
        for handler in logger.handlers:  # asammdf's own console handler
            handlers.append((handler, handler.level))
            handler.setLevel(logging.CRITICAL + 1)
        logger.setLevel(logging.WARNING)
        logger.propagate = False
        logger.addHandler(capture)
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _unraisable: None
    try:
        with (
            warnings.catch_warnings(),
            contextlib.redirect_stdout(io.StringIO()),  # asammdf prints block dumps on errors
        ):
            warnings.simplefilter("ignore")
            yield capture
    finally:
        sys.unraisablehook = hook
        for handler, level in handlers:
            handler.setLevel(level)
        for logger, level, propagate in saved:
            logger.removeHandler(capture)
            logger.setLevel(level)
            logger.propagate = propagate


def _open(path: Path, source: str) -> Any:
    """The asammdf ``MDF`` of ``path``; its failure as one line naming the file."""
    from asammdf import MDF

    why = ""
    try:
        return MDF(str(path))
    except Exception as err:  # asammdf raises anything on damaged or cut files
        why = f"{type(err).__name__}: {_one_line(err)}"
    gc.collect()  # the half-built reader's __del__ fails: let it run under _quiet's hook
    raise RecordingError(
        f"{source}: not a readable MDF file ({why}); it may be cut short (MDF writers place "
        "the channel directory after the data) or damaged: copy it again from the logger"
    )


def _start_ns(mdf: Any) -> int:
    start = mdf.header.start_time
    if not isinstance(start, dt.datetime):
        return 0
    if start.tzinfo is None:
        start = start.replace(tzinfo=dt.UTC)
    delta = start - dt.datetime(1970, 1, 1, tzinfo=dt.UTC)
    return (delta.days * 86400 + delta.seconds) * 10**9 + delta.microseconds * 1000


def read_mdf(
    path: str | Path, *, dbc: str | Path | None = None, max_decompressed: int | None = None
) -> Recording:
    """Read an MDF4 or MDF3 file (read-only) into a :class:`Recording`.

    Parameters
    ----------
    path
        The ``.mf4``/``.mdf`` file.
    dbc
        A DBC to decode CAN bus logging groups with (None: raw frames as ``/can/frames``).
    max_decompressed
        Limit on the total size of the channel groups' records [bytes] (what the file
        declares, checked before reading); None: :func:`fieldkit.recording.budget.default_limit`
        of the file's size.

    Raises
    ------
    RecordingError
        Naming the file: unreadable or cut short, no readable group, data above the limit,
        or a DBC that matches none of the logged frames.
    """
    p = Path(path)
    source = str(path)
    size = regular_file_size(p, what="an MDF file", error=RecordingError)
    budget = Budget.for_file(source, size, max_decompressed)
    with p.open("rb") as fh:
        fmt = mdf_version(fh.read(16))
    problems: list[ReadProblem] = []
    with _quiet() as capture:
        mdf = _open(p, source)
        try:
            comment = _header_comment(mdf, source, problems)
            fieldkit_made = "fieldkit recording" in comment
            declared = 0
            for g in mdf.groups:
                cg = g.channel_group
                record = int(getattr(cg, "samples_byte_nr", 0)) + int(
                    getattr(cg, "invalidation_bytes_nr", 0)
                )
                declared += int(cg.cycles_nr) * max(record, 1)
            if declared > budget.limit:
                raise RecordingError(
                    f"{source}: the channel groups declare {declared} bytes of records, "
                    f"more than the limit of {budget.limit} bytes; raise it with {OPTION}"
                )
            side = _fieldkit_side(mdf, source, problems)
            if fieldkit_made and not side and fmt == "mdf4":
                problems.append(
                    ReadProblem(
                        source,
                        "",
                        f"the {ATTACHMENT} attachment of this fieldkit MDF4 is missing or cut "
                        "short: its run metadata and calibration are lost (the file may be "
                        "truncated)",
                    )
                )
            origin = int(side.get("origin_ns", _start_ns(mdf))) if side else _start_ns(mdf)
            layouts: dict[str, Any] = side.get("streams", {}) if side else {}
            streams, bus = _groups(mdf, source, origin, layouts, problems)
            if bus:
                streams.update(_bus(mdf, p, source, bus, dbc, origin, problems))
        except RecordingError:
            raise
        except Exception as err:  # asammdf raises anything on damaged records
            raise RecordingError(
                f"{source}: the MDF file's records are unreadable ({type(err).__name__}: "
                f"{_one_line(err)}); copy it again from the logger"
            ) from None
        finally:
            with contextlib.suppress(Exception):
                mdf.close()
    problems.extend(
        ReadProblem(source, "", f"asammdf: {m}") for m in dict.fromkeys(capture.messages) if m
    )
    if not streams:
        why = "; ".join(q.what for q in problems) or "it holds no channel group with samples"
        raise RecordingError(f"{source}: no readable MDF channel group: {why}")
    for s in streams.values():
        problems.extend(codec.check_stamps(s, source))
    metadata: dict[str, Any] = {}
    calibration = None
    if not side:  # an MDF4 of a run (fieldkit export) or another tool's: the header's props
        props = _run_properties(comment)
        if props:
            try:
                metadata = dict(decode_metadata(props, source=source))
            except RecordingError as err:
                problems.append(ReadProblem(source, "", f"the run metadata is unusable: {err}"))
    if side:
        try:
            metadata = dict(decode_metadata(side.get("run", {}), source=source))
        except RecordingError as err:
            problems.append(ReadProblem(source, "", f"the run metadata is unusable: {err}"))
        cal = side.get("calibration")
        if cal:
            try:
                calibration = Calibration.from_json(json.dumps(cal), source=source)
            except (CalibrationError, ValueError, TypeError, RecursionError) as err:
                problems.append(
                    ReadProblem(source, "", f"the calibration is unusable: {_one_line(err)}")
                )
    return Recording(
        metadata=metadata,
        calibration=calibration,
        streams=streams,
        source=source,
        format=fmt,
        problems=problems,
    )


def _header_comment(mdf: Any, source: str, problems: list[ReadProblem]) -> str:
    """The header comment's text ("" with a problem when asammdf cannot parse its XML)."""
    try:
        return str(getattr(mdf.header, "comment", "") or "")
    except Exception as err:  # asammdf parses the XML lazily and raises its errors
        problems.append(
            ReadProblem(source, "", f"the header comment is unreadable: {_one_line(err)}")
        )
        return ""


def _run_properties(comment: str) -> dict[str, str]:
    """The ``fieldkit.run.<key>`` entries of a header comment's ``<common_properties>``
    ({} when the comment is no XML or holds none)."""
    if f"{RUN_PROPERTY}." not in comment:
        return {}
    try:
        root = ET.fromstring(comment)
    except ET.ParseError:
        return {}
    prefix = f"{RUN_PROPERTY}."
    return {
        e.get("name", "")[len(prefix) :]: e.text or ""
        for e in root.iter("e")
        if e.get("name", "").startswith(prefix)
    }


def _fieldkit_side(mdf: Any, source: str, problems: list[ReadProblem]) -> dict[str, Any]:
    """The ``fieldkit.json`` attachment of a fieldkit MDF4 ({} for a foreign file)."""
    if not str(getattr(mdf, "version", "")).startswith("4"):
        return {}  # MDF3 has no attachments
    for k, at in enumerate(getattr(mdf, "attachments", []) or []):
        if Path(str(getattr(at, "file_name", ""))).name != ATTACHMENT:
            continue
        if int(getattr(at, "original_size", 0) or 0) > ATTACHMENT_MAX_BYTES:
            problems.append(ReadProblem(source, "", f"attachment {ATTACHMENT} is too large"))
            return {}
        try:
            data = mdf.extract_attachment(k)[0]
            side = json.loads(bytes(data).decode("utf-8"))
        except (ValueError, RecursionError, UnicodeDecodeError, TypeError) as err:
            problems.append(
                ReadProblem(source, "", f"attachment {ATTACHMENT} is unusable: {_one_line(err)}")
            )
            return {}
        if isinstance(side, dict) and side.get("format") == FORMAT:
            return side
    return {}


def _group_topic(cg: Any, index: int, seen: set[str]) -> str:
    name = str(getattr(cg, "acq_name", "") or "").strip()
    topic = (name if name.startswith("/") else "/" + name) if name else f"/group{index}"
    base, k = topic, 1
    while topic in seen:
        topic = f"{base}_{k}"
        k += 1
    seen.add(topic)
    return topic


def _to_ns(t_s: NDArray[Any], origin: int, what: str) -> NDArray[np.int64]:
    with np.errstate(invalid="ignore", over="ignore"):
        scaled = np.rint(np.asarray(t_s, dtype=np.float64) * 1e9)
    if scaled.ndim != 1:
        raise ValueError(f"{what}: its master channel is not one column of times")
    if not (np.isfinite(scaled) & (np.abs(scaled) < MAX_TIME_NS)).all():
        raise ValueError(f"{what}: its master channel holds non-finite or out-of-range times")
    return scaled.astype(np.int64) + np.int64(origin)


def _groups(
    mdf: Any,
    source: str,
    origin: int,
    layouts: dict[str, Any],
    problems: list[ReadProblem],
) -> tuple[dict[str, Stream], list[int]]:
    """Every plain channel group as a stream; the indices of the CAN bus logging groups."""
    streams: dict[str, Stream] = {}
    bus: list[int] = []
    seen: set[str] = set()
    by_group = {int(v["group"]): (t, v) for t, v in layouts.items() if isinstance(v, dict)}
    for i, g in enumerate(mdf.groups):
        names = [c.name for c in g.channels]
        if any(n == "CAN_DataFrame" for n in names):
            bus.append(i)
            continue
        cg = g.channel_group
        if int(cg.cycles_nr) == 0:
            continue
        topic = _group_topic(cg, i, seen)
        master = mdf.masters_db.get(i)
        if master is None:
            problems.append(
                ReadProblem(
                    source,
                    topic,
                    f"channel group {i} ({topic}) has no master (time) channel; it is "
                    "skipped: log a time channel with the group",
                )
            )
            continue
        idx = [j for j in range(len(names)) if j != master]
        if not idx:
            continue
        try:
            sigs = mdf.select([(None, i, j) for j in idx], raw=False, copy_master=False)
        except Exception as err:  # asammdf: anything on damaged records; the rest still reads
            problems.append(
                ReadProblem(source, topic, f"channel group {i} is unreadable: {_one_line(err)}")
            )
            continue
        try:
            t_s = mdf.get_master(i)
        except Exception as err:  # asammdf: anything on a damaged master
            problems.append(
                ReadProblem(source, topic, f"the master channel is unusable: {_one_line(err)}")
            )
            continue
        if i in by_group:
            stream = _fieldkit_stream(by_group[i][0], by_group[i][1], sigs, source, problems)
            if stream is not None:
                streams[stream.topic] = stream
            continue
        try:
            t = _to_ns(t_s, origin, f"channel group {i} ({topic})")
        except ValueError as err:
            problems.append(ReadProblem(source, topic, f"{_one_line(err)}; the group is skipped"))
            continue
        cols: list[tuple[str, str, NDArray[Any]]] = []
        for s in sigs:
            v = np.asarray(s.samples)
            if v.ndim != 1 or v.dtype.kind not in "biuf" or len(v) != len(t):
                problems.append(
                    ReadProblem(
                        source, topic, f"channel {s.name!r} is not a numeric column; skipped"
                    )
                )
                continue
            cols.append((str(s.name), str(s.unit or ""), v))
        if not cols:
            problems.append(ReadProblem(source, topic, "the group holds no numeric channel"))
            continue
        values = np.empty((len(t), len(cols)), dtype=np.float32)
        with np.errstate(invalid="ignore", over="ignore"):
            for j, (_, _, v) in enumerate(cols):
                values[:, j] = v
        names_out = [c for c, _, _ in cols]
        if len(set(names_out)) != len(names_out):
            names_out = [
                f"{c}_{j}" if names_out.count(c) > 1 else c for j, c in enumerate(names_out)
            ]
        streams[topic] = AnalogStream(
            topic=topic,
            channels=tuple(names_out),
            sample_period_ns=int(np.median(np.diff(t))) if len(t) > 1 else 0,
            stamp_ns=t,
            log_time_ns=t.copy(),
            volts=values,
            block_starts=np.zeros(1 if len(t) else 0, dtype=np.int64),
            units={c: u for c, (_, u, _) in zip(names_out, cols, strict=True) if u},
        )
    return streams, bus


def _fieldkit_stream(
    topic: str, layout: dict[str, Any], sigs: list[Any], source: str, problems: list[ReadProblem]
) -> Stream | None:
    """A stream :func:`write_mdf4` wrote, rebuilt from its layout."""
    by_name = {str(s.name): np.asarray(s.samples) for s in sigs}
    try:
        stamps = by_name[TIME_NS].astype(np.int64)
        logs = by_name[LOG_TIME_NS].astype(np.int64)
        n = len(stamps)
        bad = [
            c
            for c, v in by_name.items()
            if v.ndim != 1 or len(v) != n or v.dtype.kind not in "biuf"
        ]
        if bad:
            raise ValueError(f"channels {bad[:4]} are not numeric columns of {n} rows")
        frame = str(layout.get("frame_id", ""))
        msgtype = str(layout["msgtype"])
        units = {str(k): str(v) for k, v in dict(layout.get("units", {})).items()}
        if layout["kind"] == "analog":
            channels = tuple(str(c) for c in layout["channels"])
            volts = np.empty((n, len(channels)), dtype=np.float32)
            for j, c in enumerate(channels):
                volts[:, j] = by_name[c]
            period = int(layout["sample_period_ns"])
            block = int(layout.get("block_size", 0)) or 1
            if not (0 <= period <= 10**10 and 1 <= block <= 10**7):
                raise ValueError("sample period or block size out of range")
            return AnalogStream(
                topic, channels, period, stamps, logs, volts,
                np.arange(0, n, block, dtype=np.int64), frame, msgtype, units,
            )  # fmt: skip
        fields: dict[str, NDArray[Any]] = {}
        for fname, spec in dict(layout["fields"]).items():
            dtype = np.dtype(str(spec["dtype"]))
            if dtype.kind not in "biuf" or dtype.itemsize > 8:
                raise ValueError(f"field {fname!r} dtype {dtype}")
            parts = [by_name[str(c)] for c in spec["columns"]]
            stacked = np.stack(parts, axis=1).astype(dtype) if parts else np.zeros((n, 0), dtype)
            fields[str(fname)] = stacked[:, 0] if int(spec["ndim"]) == 1 else stacked
        return MessageStream(topic, msgtype, logs, stamps, fields, frame, units)
    except (KeyError, TypeError, ValueError) as err:
        problems.append(ReadProblem(source, topic, f"does not match its fieldkit layout ({err})"))
        return None


# --- CAN bus logging -----------------------------------------------------------------------


def _bus(
    mdf: Any,
    p: Path,
    source: str,
    groups: list[int],
    dbc: str | Path | None,
    origin: int,
    problems: list[ReadProblem],
) -> dict[str, Stream]:
    """The CAN bus logging groups: decoded ``/can/<Message>`` streams, or ``/can/frames``."""
    frames = _frames(mdf, groups, origin, source)
    if dbc is None:
        return {"/can/frames": frames}
    import cantools

    dbc_path = Path(dbc)
    text = read_bounded_bytes(dbc_path, max_bytes=DBC_MAX_BYTES, what="DBC", error=RecordingError)
    if dbc_path.suffix.lower() not in (".dbc", ".arxml"):
        raise RecordingError(f"DBC {dbc_path}: name it *.dbc (or *.arxml) to decode {source}")
    try:
        db = cantools.database.load_string(text.decode("utf-8", "replace"), database_format="dbc")
    except Exception as err:  # cantools raises its own parse errors and others
        raise RecordingError(f"DBC {dbc_path}: not a readable DBC ({str(err)[:120]})") from None
    messages = getattr(db, "messages", [])
    names = sorted((m.name for m in messages), key=len, reverse=True)
    decoded = mdf.extract_bus_logging({"CAN": [(str(dbc_path), 0)]})
    out: dict[str, Stream] = {}
    try:
        for i, g in enumerate(decoded.groups):
            cg = g.channel_group
            if int(cg.cycles_nr) == 0:
                continue
            label = f"{getattr(cg, 'comment', '')} {getattr(cg, 'acq_name', '')}"
            words = set(label.replace(",", " ").split())
            message = next((n for n in names if n in words), f"group{i}")
            master = decoded.masters_db.get(i)
            idx = [j for j in range(len(g.channels)) if j != master]
            sigs = decoded.select([(None, i, j) for j in idx], raw=False, copy_master=False)
            t = _to_ns(decoded.get_master(i), _start_ns(decoded), f"message {message}")
            fields = {
                str(s.name): np.asarray(s.samples, dtype=np.float64)
                for s in sigs
                if np.asarray(s.samples).dtype.kind in "biuf"
            }
            units = {str(s.name): str(s.unit or "") for s in sigs}
            topic = f"/can/{message}"
            while topic in out:
                topic += "_"
            out[topic] = MessageStream(
                topic, f"dbc/{message}", t, t.copy(), fields, units={k: units[k] for k in fields}
            )
    finally:
        decoded.close()
    if not out:
        ids = sorted({int(x) for x in frames.fields["arbitration_id"][:100_000]})
        shown = ", ".join(f"0x{x:X}" for x in ids[:8]) + (" ..." if len(ids) > 8 else "")
        raise RecordingError(
            f"DBC {dbc_path} matches none of the {len(frames)} CAN frames logged in {source} "
            f"(ids {shown or 'none'}); give the DBC of this vehicle's bus in the channel map "
            "[can] dbc"
        )
    return out


def _frames(mdf: Any, groups: list[int], origin: int, source: str) -> MessageStream:
    """The raw CAN frames of the bus logging groups, in time order (``can/frames``)."""
    parts: dict[str, list[NDArray[Any]]] = {"t": [], "id": [], "dlc": [], "data": [], "ch": []}
    for i in groups:
        names = [c.name for c in mdf.groups[i].channels]

        def get(name: str, i: int = i, names: list[str] = names) -> NDArray[Any] | None:
            if name not in names:
                return None
            return np.asarray(mdf.get(group=i, index=names.index(name), raw=True).samples)

        ids = get("CAN_DataFrame.ID")
        data = get("CAN_DataFrame.DataBytes")
        if ids is None or data is None:
            continue
        n = len(ids)
        dlc = get("CAN_DataFrame.DLC")
        ch = get("CAN_DataFrame.BusChannel")
        t = _to_ns(mdf.get_master(i), origin, f"CAN group {i}")
        block = np.zeros((n, 64), dtype=np.uint8)
        raw = np.asarray(data)
        if raw.ndim == 2:
            w = min(raw.shape[1], 64)
            block[:, :w] = raw[:, :w]
        else:  # variable-length records: one bytes object per frame
            for k, row in enumerate(raw):
                b = bytes(row)[:64]
                block[k, : len(b)] = np.frombuffer(b, dtype=np.uint8)
        parts["t"].append(t)
        parts["id"].append(ids.astype(np.int64) & 0x1FFFFFFF)
        parts["dlc"].append(dlc.astype(np.int64) if dlc is not None else np.full(n, 8))
        parts["data"].append(block)
        parts["ch"].append(ch.astype(np.int64) if ch is not None else np.ones(n, np.int64))
    if not parts["t"]:
        t0 = np.zeros(0, dtype=np.int64)
        return MessageStream(
            "/can/frames", "can/frames", t0, t0.copy(),
            {"arbitration_id": t0.copy(), "dlc": t0.copy(),
             "data": np.zeros((0, 64), np.uint8), "channel": t0.copy()},
        )  # fmt: skip
    t = np.concatenate(parts["t"])
    order = np.argsort(t, kind="stable")
    fields = {
        "arbitration_id": np.concatenate(parts["id"])[order],
        "dlc": np.concatenate(parts["dlc"]).astype(np.int64)[order],
        "data": np.concatenate(parts["data"])[order],
        "channel": np.concatenate(parts["ch"])[order],
    }
    return MessageStream("/can/frames", "can/frames", t[order], t[order].copy(), fields)


# --- writing -------------------------------------------------------------------------------


def _xml(text: str) -> str:
    for a, b in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;")):
        text = text.replace(a, b)
    return text


def write_mdf4(rec: Recording, path: str | Path) -> None:
    """Write ``rec`` as MDF4 (atomically): one channel group per stream, with units.

    Each group's master is the time from the file's start [s]; analog channels are float32
    (``"V"`` unless the stream states a unit), message fields one channel per column
    (``<field>.<i>`` for vectors). The embedded ``fieldkit.json`` attachment carries the run
    metadata, the calibration and each stream's layout, and ``time_ns``/``log_time_ns``
    channels the exact stamps [ns], so :func:`read_mdf` gives the recording back.
    """
    from asammdf import MDF, Signal

    firsts = [int(s.stamp_ns[0]) for s in rec.streams.values() if len(s)]
    origin = (min(firsts) // 1000) * 1000 if firsts else 0  # the header holds microseconds
    layouts: dict[str, Any] = {}
    with _quiet():
        mdf = MDF(version="4.10")
        try:
            mdf.header.start_time = dt.datetime.fromtimestamp(origin // 1000 / 1e6, tz=dt.UTC)
            for k, (topic, s) in enumerate(rec.streams.items()):
                stamps = np.asarray(s.stamp_ns, dtype=np.int64)
                t_s = (stamps - origin).astype(np.float64) * 1e-9
                sigs = [
                    Signal(stamps, t_s, name=TIME_NS, unit="ns"),
                    Signal(np.asarray(s.log_time_ns, dtype=np.int64), t_s, name=LOG_TIME_NS,
                           unit="ns"),
                ]  # fmt: skip
                layout: dict[str, Any] = {
                    "group": k,
                    "msgtype": s.msgtype,
                    "frame_id": s.frame_id,
                    "units": dict(s.units),
                }
                if isinstance(s, AnalogStream):
                    sizes = np.diff(np.append(s.block_starts, len(s)))
                    layout.update(
                        kind="analog",
                        channels=list(s.channels),
                        sample_period_ns=int(s.sample_period_ns),
                        block_size=int(sizes.max()) if len(sizes) else 0,
                    )
                    for j, ch in enumerate(s.channels):
                        unit = s.units.get(ch, "V" if not s.units else "")
                        v = np.ascontiguousarray(s.volts[:, j], dtype=np.float32)
                        sigs.append(Signal(v, t_s, name=ch, unit=unit))
                else:
                    fields: dict[str, Any] = {}
                    for name, value in s.fields.items():
                        v = np.asarray(value)
                        cols = [name] if v.ndim == 1 else [f"{name}.{i}" for i in range(v.shape[1])]
                        fields[name] = {"columns": cols, "dtype": v.dtype.str, "ndim": v.ndim}
                        v2 = v.reshape(len(v), int(np.prod(v.shape[1:])))
                        for i, col in enumerate(cols):
                            data = np.ascontiguousarray(v2[:, i])
                            if data.dtype == np.bool_:
                                data = data.astype(np.uint8)
                            sigs.append(Signal(data, t_s, name=col, unit=s.units.get(name, "")))
                    layout.update(kind="messages", fields=fields)
                mdf.append(sigs, acq_name=topic, comment=s.msgtype)
                layouts[topic] = layout
            side = {
                "format": FORMAT,
                "version": VERSION,
                "origin_ns": origin,
                "run": encode_metadata(rec.metadata),
                "calibration": rec.calibration.to_dict() if rec.calibration is not None else None,
                "streams": layouts,
            }
            blob = json.dumps(side, sort_keys=True).encode("utf-8")
            mdf.attach(
                blob, file_name=ATTACHMENT, comment="fieldkit run metadata, calibration, layout",
                embedded=True, mime="application/json",
            )  # fmt: skip
            props = "".join(
                f'<e name="{RUN_PROPERTY}.{_xml(k)}">{_xml(v)}</e>'
                for k, v in encode_metadata(rec.metadata).items()
            )
            mdf.header.comment = (
                f"<HDcomment><TX>fieldkit recording {_xml(str(rec.metadata.get('run_id', '')))}"
                f"</TX><common_properties>{props}</common_properties></HDcomment>"
            )
            target = Path(path)
            with (
                atomic_path(target, durable=False, mode=NEW_FILE_MODE) as tmp,
                tmp.open("wb") as fh,
            ):
                mdf.save(fh, overwrite=True)
        finally:
            mdf.close()
