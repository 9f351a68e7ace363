"""CAN bus logs: Vector BLF and ASC files read with python-can, decoded with a DBC by cantools.

:func:`read_can_log` returns a :class:`~fieldkit.recording.model.Recording` holding one
:class:`~fieldkit.recording.model.MessageStream` per DBC message the log carries (topic
``/can/<Message>``, msgtype ``dbc/<Message>``, one float64 field per signal in the DBC's
unit), or, without a DBC, the raw frames as ``/can/frames``. Frame times are int64
nanoseconds on the logger's clock (``stamp_ns`` = ``log_time_ns``). :func:`write_can_log`
encodes ``/can/<Message>`` streams back into frames and writes BLF or ASC by suffix.

A log is never trusted: a special file is refused before it is opened, a BLF container
declares its uncompressed size and is decompressed under the file's
:class:`~fieldkit.recording.budget.Budget`, the number of frames is bounded by the file's
size, and a damaged or cut file yields the frames before the damage with a
:class:`~fieldkit.recording.model.Truncation`. See ``docs/can.md``.
"""

from __future__ import annotations

import datetime as dt
import functools
import math
import struct
import zlib
from array import array
from collections.abc import Generator, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, cast

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import RecordingError
from fieldkit.core.files import MIB, read_bounded_text, regular_file_size
from fieldkit.recording.budget import Budget
from fieldkit.recording.model import MessageStream, ReadProblem, Recording, Truncation

FRAMES_TOPIC = "/can/frames"
"""Topic of the raw frames of a log read without a DBC."""
FRAMES_MSGTYPE = "can/frames"
"""Msgtype of the raw frames stream."""
TOPIC_PREFIX = "/can/"
"""Prefix of the topic of each decoded DBC message: ``/can/<Message>``."""
MSGTYPE_PREFIX = "dbc/"
"""Prefix of the msgtype of each decoded DBC message: ``dbc/<Message>``."""
MAX_DATA_BYTES = 64
"""Longest CAN frame payload (CAN FD) [bytes]; raw ``data`` rows are padded to it."""
EXTENDED_FLAG = 0x8000_0000
"""Bit set in a raw frame's ``arbitration_id`` when the id is 29-bit (as ASAM MDF does)."""
ID_MASK = 0x1FFF_FFFF
"""The identifier bits of an ``arbitration_id``."""
DBC_MAX_BYTES = 16 * MIB
"""Largest DBC file read [bytes]; a vehicle's whole database is a few megabytes."""
MIN_FRAME_LIMIT = 1 << 20
"""Fewest frames any log may hold before the frame bound stops reading."""
PLAUSIBLE_EPOCH_S = (631_152_000.0, 4_102_444_800.0)
"""Start times [s since the Unix epoch] taken as wall-clock times: 1990 to 2100 (BLF stores
no time before 1990)."""
SPRAYER_DBC = Path(__file__).resolve().parents[1] / "data" / "sprayer.dbc"
"""The synthetic sprayer's CAN database (``GroundSpeed``, ``GnssTime``; see ``docs/can.md``)."""
SUFFIXES = {".blf": "blf", ".asc": "asc"}
"""File suffix -> format :func:`write_can_log` writes."""


BLF_MAGIC = b"LOGG"
"""First bytes of a Vector BLF file."""
ASC_OPENINGS = ("date ", "base ", "internal events logged", "no internal events logged")
"""How the first line of a Vector ASC log (after ``//`` comments) starts, lower case."""


def is_asc(head: bytes) -> bool:
    """Whether the first bytes of a file are a Vector ASC log's header."""
    text = head.decode("utf-8", errors="replace").lstrip("\ufeff")
    for line in text.splitlines()[:20]:
        stripped = line.strip().lower()
        if not stripped or stripped.startswith("//"):
            continue
        return stripped.startswith(ASC_OPENINGS)
    return False


def frame_limit(file_bytes: int) -> int:
    """Most frames a log of ``file_bytes`` [bytes] may yield: one per byte of file, at least
    :data:`MIN_FRAME_LIMIT` (a BLF frame takes 48 bytes before compression and zlib does not
    compress a live bus 48 times; an ASC line takes 30 characters or more)."""
    return max(MIN_FRAME_LIMIT, int(file_bytes))


# --------------------------------------------------------------------------------------------
# DBC


def load_dbc(path: str | Path) -> Any:
    """The cantools database of the DBC file ``path`` (read bounded, at most 16 MiB).

    Raises
    ------
    RecordingError
        One line naming the DBC: unreadable, not a regular file, too large, not text, or
        not a DBC cantools parses.
    """
    text = read_bounded_text(path, max_bytes=DBC_MAX_BYTES, what="DBC", error=RecordingError)
    try:
        return _parse_dbc(text)
    except RecursionError as err:
        raise RecordingError(f"DBC {path}: not a DBC cantools reads: nested too deeply") from err
    except Exception as err:  # cantools raises its own errors and ValueErrors alike
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise RecordingError(
            f"DBC {path}: not a DBC cantools reads ({first[:200]}); give a valid DBC file"
        ) from err


@functools.lru_cache(maxsize=8)
def _parse_dbc(text: str) -> Any:
    """cantools' database of a DBC's text (cached: a batch decodes every log with one DBC;
    callers only read it)."""
    import cantools

    return cantools.database.load_string(text, database_format="dbc", strict=True)


def _ids(values: Any, limit: int = 5) -> str:
    shown = [f"0x{int(v):X}" for v in list(values)[:limit]]
    more = "" if len(values) <= limit else f" and {len(values) - limit} more"
    return ", ".join(shown) + more


def decode_frames(
    t_ns: NDArray[np.int64],
    arbitration_id: NDArray[np.int64],
    data: NDArray[np.uint8],
    dlc: NDArray[np.int64],
    dbc_path: str | Path,
    *,
    source: str,
    problems: list[ReadProblem] | None = None,
) -> dict[str, MessageStream]:
    """Decode raw CAN frames into one stream per DBC message.

    Parameters
    ----------
    t_ns
        Frame times [ns], shape ``(n,)``.
    arbitration_id
        Frame identifiers, shape ``(n,)`` (bit 31, the extended flag, is ignored).
    data
        Payloads, shape ``(n, k)`` zero-padded, ``k <= 64`` [bytes].
    dlc
        Payload length of each frame [bytes], shape ``(n,)``.
    dbc_path
        The DBC file.
    source
        The log, named in errors and problems.
    problems
        Receives a :class:`ReadProblem` for frames whose id the DBC lacks (counted) and for
        frames shorter than their message (per message); None: they are dropped silently.

    Returns
    -------
    dict
        ``"/can/<Message>"`` -> :class:`MessageStream` with msgtype ``"dbc/<Message>"``, one
        float64 field per signal (scaled, in ``units``), times from ``t_ns``.

    Raises
    ------
    RecordingError
        When the log has frames but none of their ids is in the DBC (names the log, the DBC,
        ids of each and what to do), or when the DBC cannot be read.
    """
    db = load_dbc(dbc_path)
    t = np.asarray(t_ns, dtype=np.int64)
    ids = np.asarray(arbitration_id, dtype=np.int64) & ID_MASK
    payload = np.asarray(data, dtype=np.uint8)
    lengths = np.asarray(dlc, dtype=np.int64)
    n = t.shape[0]
    if not (ids.shape[0] == lengths.shape[0] == payload.shape[0] == n) or payload.ndim != 2:
        raise RecordingError(
            f"{source}: CAN frame arrays disagree in length (t {n}, ids {ids.shape[0]}, "
            f"data {payload.shape}, dlc {lengths.shape[0]})"
        )
    by_id: dict[int, Any] = {int(m.frame_id) & ID_MASK: m for m in db.messages}
    present = np.unique(ids)
    known = [int(i) for i in present if int(i) in by_id]
    if n and not known:
        dbc_ids = sorted(by_id)
        raise RecordingError(
            f"{source}: none of the log's CAN ids ({_ids(present)}) is in DBC {dbc_path} "
            f"(ids {_ids(dbc_ids) or 'none'}); give the DBC of the bus this log was recorded on"
        )
    sink: list[ReadProblem] = problems if problems is not None else []
    unknown = ~np.isin(ids, np.asarray(known, dtype=np.int64))
    if unknown.any():
        missing = np.unique(ids[unknown])
        sink.append(
            ReadProblem(
                source,
                FRAMES_TOPIC,
                f"{int(unknown.sum())} frames with {len(missing)} CAN ids not in DBC "
                f"{dbc_path} ({_ids(missing)}) were skipped",
            )
        )
    out: dict[str, MessageStream] = {}
    for frame_id in known:
        msg = by_id[frame_id]
        rows = np.flatnonzero(ids == frame_id)
        short = lengths[rows] < msg.length
        if short.any():
            first = int(rows[np.flatnonzero(short)[0]])
            sink.append(
                ReadProblem(
                    source,
                    TOPIC_PREFIX + msg.name,
                    f"{int(short.sum())} frames of {msg.name} (0x{frame_id:X}) are shorter than "
                    f"its {msg.length} bytes and were skipped",
                    where=f"frame {first}",
                )
            )
            rows = rows[~short]
        stream, failed = _decode_message(msg, t[rows], payload[rows])
        if failed:
            sink.append(
                ReadProblem(
                    source,
                    stream.topic,
                    f"{failed} frames of {msg.name} did not decode (a multiplexer value the DBC "
                    "lacks?); their signals are NaN",
                )
            )
        out[stream.topic] = stream
    return out


def _decode_message(
    msg: Any, t: NDArray[np.int64], payload: NDArray[np.uint8]
) -> tuple[MessageStream, int]:
    """One message's frames decoded by cantools (scaled, choices as numbers), and how many
    frames cantools could not decode (their signals NaN)."""
    names = [s.name for s in msg.signals]
    values = {name: np.full(t.shape[0], np.nan, dtype=np.float64) for name in names}
    width = min(int(msg.length), payload.shape[1])
    blob = np.ascontiguousarray(payload[:, :width]).tobytes()
    decode = msg.decode
    failed = 0
    for k in range(t.shape[0]):
        frame = blob[k * width : (k + 1) * width]
        try:
            decoded = decode(frame, decode_choices=False, scaling=True, allow_truncated=True)
        except Exception:  # a multiplexer value the DBC lacks: leave NaN
            failed += 1
            continue
        for name, value in decoded.items():
            values[name][k] = float(value)
    units = {s.name: s.unit for s in msg.signals if s.unit}
    stream = MessageStream(
        TOPIC_PREFIX + msg.name, MSGTYPE_PREFIX + msg.name, t.copy(), t.copy(), values, units=units
    )
    return stream, failed


# --------------------------------------------------------------------------------------------
# Reading


@dataclass
class _Frames:
    """Frames collected from a log, compactly (arrays, not python-can Messages)."""

    t_s: array[float]
    ids: array[int]
    dlc: array[int]
    channel: array[int]
    data: bytearray
    """``MAX_DATA_BYTES`` per frame, zero-padded."""

    @classmethod
    def empty(cls) -> _Frames:
        return cls(array("d"), array("q"), array("q"), array("q"), bytearray())

    def add(self, msg: Any) -> None:
        self.t_s.append(float(msg.timestamp))
        ident = int(msg.arbitration_id) & ID_MASK
        self.ids.append(ident | EXTENDED_FLAG if msg.is_extended_id else ident)
        payload = bytes(msg.data)[:MAX_DATA_BYTES]
        self.dlc.append(len(payload))
        chan = msg.channel if isinstance(msg.channel, int) else 0
        self.channel.append(int(chan))
        self.data += payload.ljust(MAX_DATA_BYTES, b"\x00")

    def __len__(self) -> int:
        return len(self.t_s)


class _LogCut(Exception):
    """The log ends inside an object."""


def _blf_reader_class() -> Any:
    """A python-can BLF reader whose containers decompress under a budget."""
    import can
    from can.io import blf

    class BoundedBLFReader(can.BLFReader):
        """python-can's reader with bounded container decompression and strict lengths."""

        def __init__(self, file: Any, budget: Budget) -> None:
            super().__init__(file)
            self.budget = budget
            self.good_offset = int(self.file.tell())

        def __iter__(self) -> Generator[can.Message, None, None]:
            base = blf.OBJ_HEADER_BASE_STRUCT
            while True:
                head = self.file.read(base.size)
                if not head:
                    break
                if len(head) < base.size:
                    raise _LogCut("cut inside an object header")
                signature, _, _, obj_size, obj_type = base.unpack(head)
                if signature != b"LOBJ":
                    raise blf.BLFParseError("no object signature where an object must start")
                if obj_size < base.size:
                    raise blf.BLFParseError(f"an object declares {obj_size} bytes")
                body = self.file.read(obj_size - base.size)
                if len(body) < obj_size - base.size:
                    if obj_type == blf.LOG_CONTAINER and len(body) > blf.LOG_CONTAINER_STRUCT.size:
                        # the frames of a cut container's readable part: zlib inflates a
                        # cut stream as far as it goes
                        yield from self._container(body, cut=True)
                    raise _LogCut("cut inside an object")
                self.file.read(obj_size % 4)
                if obj_type == blf.LOG_CONTAINER:
                    yield from self._container(body, cut=False)
                self.good_offset = int(self.file.tell())
            self.stop()

        def _container(self, body: bytes, *, cut: bool) -> Generator[can.Message, None, None]:
            """The frames of one container object's body (``cut``: its readable part)."""
            if len(body) < blf.LOG_CONTAINER_STRUCT.size:
                raise blf.BLFParseError("a container shorter than its header")
            method, size = blf.LOG_CONTAINER_STRUCT.unpack_from(body)
            packed = body[blf.LOG_CONTAINER_STRUCT.size :]
            where = f"the container at byte {self.good_offset}"
            if method == blf.NO_COMPRESSION:
                plain = packed
            elif method == blf.ZLIB_DEFLATE:
                self.budget.claim(int(size), where)
                try:
                    plain = zlib.decompressobj().decompress(packed, int(size) + 1)
                except zlib.error:
                    if not cut:
                        raise
                    return  # the cut fell where the stream is not yet decodable
                if len(plain) > size:
                    raise blf.BLFParseError(f"{where} inflates beyond its {size} bytes")
            else:
                raise blf.BLFParseError(f"{where} has unknown compression {method}")
            yield from self._progressing(self._parse_container(plain), where)

        def _progressing(
            self, messages: Iterator[can.Message], where: str
        ) -> Generator[can.Message, None, None]:
            """``messages``, stopped where python-can's parser stays on one object (one
            declaring 0 bytes would yield for ever): its position must grow per frame."""
            last = -1
            for msg in messages:
                pos = getattr(self, "_pos", None)
                if isinstance(pos, int):
                    if pos <= last:
                        raise blf.BLFParseError(f"an object in {where} declares no length")
                    last = pos
                yield msg

    return BoundedBLFReader


def _collect(
    messages: Iterator[Any], frames: _Frames, limit: int, source: str
) -> tuple[int, str | None]:
    """Frames of ``messages`` into ``frames`` (data frames only); (skipped, why stopped)."""
    skipped = 0
    for msg in messages:
        if msg.is_error_frame or msg.is_remote_frame:
            skipped += 1
            continue
        if len(frames) >= limit:
            return skipped, f"more than {limit} frames, the most a file of its size may hold"
        frames.add(msg)
    return skipped, None


def _plausible_start_ns(start_s: float | None) -> int | None:
    if start_s is None or not math.isfinite(start_s):
        return None
    lo, hi = PLAUSIBLE_EPOCH_S
    return round(start_s * 1e3) * 1_000_000 if lo <= start_s < hi else None


def _read_blf(
    p: Path, size: int, budget: Budget, frames: _Frames
) -> tuple[float | None, Truncation | None, list[ReadProblem]]:
    import can

    problems: list[ReadProblem] = []
    cls = _blf_reader_class()
    with p.open("rb") as fh:
        try:
            reader = cls(fh, budget)
        except (struct.error, can.io.blf.BLFParseError) as err:
            raise RecordingError(
                f"{p}: not a BLF file python-can reads: the file header is damaged or cut "
                f"({err or 'short header'})"
            ) from err
        start = float(reader.start_timestamp) or None
        why: str | None
        try:
            skipped, why = _collect(iter(reader), frames, frame_limit(size), str(p))
        except _LogCut as err:
            skipped, why = 0, str(err)
        except (struct.error, can.io.blf.BLFParseError, zlib.error, ValueError) as err:
            skipped, why = 0, f"damaged: {err or type(err).__name__}"
        good = int(reader.good_offset)
        declared = int(reader.file_size)
    if why is None and declared > size:
        why = f"the file is shorter than the {declared} bytes its header declares"
    if skipped:
        problems.append(ReadProblem(str(p), "", f"{skipped} error or remote frames skipped"))
    cut = None
    if why is not None:
        last = round(frames.t_s[-1] * 1e9) if len(frames) else None
        cut = Truncation(good, last, why)
    return start, cut, problems


class _Lines:
    """A binary file's lines as text for python-can's ASC reader, counting bytes consumed."""

    def __init__(self, fh: Any) -> None:
        self.fh = fh
        self.done = 0
        """Bytes of the lines before the one being parsed [bytes]."""
        self._next = 0

    def __iter__(self) -> Iterator[str]:
        for raw in self.fh:
            self.done = self._next
            self._next += len(raw)
            yield raw.decode("utf-8", errors="replace")
        self.done = self._next

    def close(self) -> None:
        """python-can closes its file when done; the caller owns it."""


_LINE_ERRORS = (ValueError, IndexError, KeyError, TypeError, OverflowError)
"""What python-can's ASC parser raises on a line it cannot read."""


def _asc_reader_class() -> Any:
    """python-can's ASC reader that can go on after a damaged line with the header it had."""
    import can

    class ResumingASCReader(can.ASCReader):
        """Resumes with ``resume`` = (start time [s], base, date, timestamps format) instead
        of a header."""

        def __init__(self, file: Any, *, relative: bool, resume: tuple[Any, ...] | None) -> None:
            super().__init__(file, relative_timestamp=relative)
            self.resume = resume

        def _extract_header(self) -> None:
            if self.resume is None:
                super()._extract_header()
                return
            self.start_time, base, self.date, self.timestamps_format = self.resume
            self.base = base
            self._converted_base = self._check_base(base)

        def state(self) -> tuple[Any, ...]:
            return (self.start_time, self.base, self.date, self.timestamps_format)

    return ResumingASCReader


def _date_ok(date: str | None) -> bool:
    """Whether python-can reads the ASC ``date`` header (None: there is none)."""
    import can

    if date is None:
        return True
    try:
        can.ASCReader._datetime_to_timestamp(date)
    except _LINE_ERRORS:
        return False
    return True


def _read_asc(
    p: Path, size: int
) -> tuple[_Frames, float | None, Truncation | None, list[ReadProblem]]:
    cls = _asc_reader_class()
    problems: list[ReadProblem] = []
    limit = frame_limit(size)
    for relative in (False, True):
        frames = _Frames.empty()
        skipped = 0
        why: str | None = None
        damaged: list[tuple[int, str]] = []
        header: tuple[Any, ...] | None = None
        with p.open("rb") as fh:
            lines = _Lines(fh)
            while True:
                reader = cls(cast(TextIO, lines), relative=relative, resume=header)
                try:
                    n_skipped, why = _collect(iter(reader), frames, limit, str(p))
                    skipped += n_skipped
                    break
                except _LINE_ERRORS as err:
                    if header is None and not _date_ok(reader.date):
                        break
                    damaged.append((lines.done, str(err)[:80] or type(err).__name__))
                    header = reader.state()
            date = reader.date
        if not relative and not _date_ok(date):
            problems.append(
                ReadProblem(
                    str(p),
                    "",
                    f"the date header {str(date)[:40]!r} is not a date python-can reads; frame "
                    "times are relative to the log's start",
                )
            )
            continue
        start = float(reader.start_time) if not relative and date is not None else None
        if reader.timestamps_format == "relative":  # each time is since the event before it
            origin = start or 0.0
            steps = np.frombuffer(frames.t_s, dtype=np.float64) - origin
            frames.t_s = array("d", (origin + np.cumsum(steps)).tolist())
            if skipped:
                problems.append(
                    ReadProblem(
                        str(p),
                        "",
                        "timestamps are relative (each since the event before it) and summed "
                        "over the data frames: the steps of the skipped frames are missing",
                    )
                )
        break
    if damaged:
        at, what = damaged[0]
        problems.append(
            ReadProblem(
                str(p),
                "",
                f"{len(damaged)} damaged lines skipped (the first: {what})",
                where=f"byte {at}",
            )
        )
    if skipped:
        problems.append(ReadProblem(str(p), "", f"{skipped} error or remote frames skipped"))
    if why is None and not _asc_ends(p, size):
        why = "the log ends without its End TriggerBlock line: cut short"
    cut = None
    if why is not None:
        last = round(frames.t_s[-1] * 1e9) if len(frames) else None
        cut = Truncation(lines.done, last, why)
    return frames, start, cut, problems


def _asc_ends(p: Path, size: int) -> bool:
    """Whether an ASC log with a trigger block ends with its ``End TriggerBlock`` line."""
    with p.open("rb") as fh:
        head = fh.read(4096).lower()
        fh.seek(max(0, size - 256))
        tail = fh.read(256).lower()
    return b"begin triggerblock" not in head or b"end triggerblock" in tail


def read_can_log(
    path: str | Path, *, dbc: str | Path | None = None, max_decompressed: int | None = None
) -> Recording:
    """Read a Vector BLF or ASC CAN log (sniffed by content), decoded with ``dbc`` if given.

    Parameters
    ----------
    path
        The log (read-only; a regular file).
    dbc
        The DBC of the bus; None: the raw frames as ``/can/frames``.
    max_decompressed
        Limit on the BLF containers' total uncompressed size [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the file's size.

    Returns
    -------
    Recording
        Format ``"blf"`` or ``"asc"``; ``metadata["start_time_ns"]`` is the log's start
        (BLF header, ASC ``date``) when it is a wall-clock time [ns since the Unix epoch].

    Raises
    ------
    RecordingError
        One line naming the file: not a regular file, not a BLF/ASC log, a DBC that does
        not match it (see :func:`decode_frames`) or a bad DBC.
    """
    p = Path(path)
    size = regular_file_size(p, what="a CAN log", error=RecordingError)
    try:
        with p.open("rb") as fh:
            head = fh.read(4096)
    except OSError as err:
        raise RecordingError(f"{p}: cannot be read: {err.strerror or err}") from err
    if head.startswith(BLF_MAGIC):
        fmt = "blf"
    elif is_asc(head):
        fmt = "asc"
    else:
        raise RecordingError(
            f"{p}: not a Vector BLF or ASC CAN log: it starts with {head[:8]!r}; give a .blf "
            "or .asc log"
        )
    frames = _Frames.empty()
    if fmt == "blf":
        budget = Budget.for_file(str(p), size, max_decompressed)
        start, cut, problems = _read_blf(p, size, budget, frames)
    else:
        frames, start, cut, problems = _read_asc(p, size)
    n = len(frames)
    t_s = np.frombuffer(frames.t_s, dtype=np.float64) if n else np.zeros(0)
    t_ns, ok = _to_ns(t_s, start)
    ids = np.frombuffer(frames.ids, dtype=np.int64) if n else np.zeros(0, np.int64)
    dlc = np.frombuffer(frames.dlc, dtype=np.int64) if n else np.zeros(0, np.int64)
    chan = np.frombuffer(frames.channel, dtype=np.int64) if n else np.zeros(0, np.int64)
    data = np.frombuffer(bytes(frames.data), dtype=np.uint8).reshape(n, MAX_DATA_BYTES)
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        problems.append(
            ReadProblem(
                str(p),
                "",
                f"{int((~ok).sum())} frames with times int64 nanoseconds cannot hold skipped",
                where=f"frame {bad}",
            )
        )
        t_ns, ids, dlc, chan, data = t_ns[ok], ids[ok], dlc[ok], chan[ok], data[ok]
        n = int(ok.sum())
    order = np.argsort(t_ns, kind="stable")
    if np.any(order != np.arange(n)):
        problems.append(ReadProblem(str(p), "", "frames out of time order; sorted by time"))
        t_ns, ids, dlc, chan, data = t_ns[order], ids[order], dlc[order], chan[order], data[order]
    if dbc is None:
        streams: dict[str, Any] = {
            FRAMES_TOPIC: MessageStream(
                FRAMES_TOPIC,
                FRAMES_MSGTYPE,
                t_ns.copy(),
                t_ns.copy(),
                {
                    "arbitration_id": ids.copy(),
                    "dlc": dlc.copy(),
                    "data": data.copy(),
                    "channel": chan.copy(),
                },
                units={"dlc": "bytes"},
            )
        }
    else:
        streams = dict(decode_frames(t_ns, ids, data, dlc, dbc, source=str(p), problems=problems))
    metadata: dict[str, Any] = {}
    start_ns = _plausible_start_ns(start)
    if start_ns is not None:
        metadata["start_time_ns"] = start_ns
    return Recording(
        metadata, None, streams, source=str(p), format=fmt, problems=problems, truncated_at=cut
    )


def _to_ns(
    t_s: NDArray[np.float64], start_s: float | None
) -> tuple[NDArray[np.int64], NDArray[np.bool_]]:
    """Frame times [s] as int64 [ns] and which of them int64 nanoseconds hold.

    Times are taken relative to the whole-millisecond start, then the start is added, so an
    epoch time keeps the float's precision (about 0.24 us in 2026); a start that is no
    wall-clock time (:data:`PLAUSIBLE_EPOCH_S`) is not added (times from the log's start).
    """
    finite = start_s is not None and math.isfinite(start_s) and abs(start_s) < 1e15
    origin_ms = round(start_s * 1e3) if finite and start_s is not None else 0
    lo, hi = PLAUSIBLE_EPOCH_S
    keep_ms = origin_ms if lo * 1e3 <= origin_ms < hi * 1e3 else 0
    with np.errstate(invalid="ignore", over="ignore"):
        rel = np.rint((t_s - origin_ms / 1e3) * 1e9)
    ok = np.isfinite(rel) & (np.abs(rel) < 2.0**62)
    t_ns = np.where(ok, rel, 0.0).astype(np.int64) + np.int64(keep_ms * 1_000_000)
    return t_ns, ok


# --------------------------------------------------------------------------------------------
# Writing


def _encode_frames(
    streams: Mapping[str, MessageStream], db: Any, dbc_path: str | Path
) -> list[tuple[int, int, Any, bytes]]:
    """(time [ns], order, cantools message, payload) of every row of every stream."""
    rows: list[tuple[int, int, Any, bytes]] = []
    for k, (topic, s) in enumerate(streams.items()):
        name = topic[len(TOPIC_PREFIX) :] if topic.startswith(TOPIC_PREFIX) else ""
        try:
            msg = db.get_message_by_name(name)
        except KeyError as err:
            held = ", ".join(m.name for m in db.messages)
            raise RecordingError(
                f"write_can_log: topic {topic!r} names no message of DBC {dbc_path} "
                f"(messages: {held}); name streams /can/<Message>"
            ) from err
        names = [sig.name for sig in msg.signals]
        missing = [n for n in names if n not in s.fields]
        if missing:
            raise RecordingError(
                f"write_can_log: topic {topic!r} lacks signals {missing} of {msg.name} "
                f"in DBC {dbc_path}; give every signal"
            )
        cols = {n: np.asarray(s.fields[n], dtype=np.float64) for n in names}
        times = np.asarray(s.log_time_ns, dtype=np.int64)
        for i in range(len(s)):
            values = {n: _signal_value(msg, n, float(cols[n][i])) for n in names}
            try:
                payload = msg.encode(values, scaling=True, strict=True)
            except Exception as err:  # cantools EncodeError: out of range
                raise RecordingError(
                    f"write_can_log: {topic} row {i}: {err}; keep the values in the DBC's ranges"
                ) from err
            rows.append((int(times[i]), k, msg, bytes(payload)))
    rows.sort(key=lambda r: (r[0], r[1]))
    return rows


def _signal_value(msg: Any, name: str, value: float) -> float | int:
    sig = msg.get_signal_by_name(name)
    if not math.isfinite(value):
        raise RecordingError(f"write_can_log: {msg.name}.{name} = {value} is not finite")
    return value if sig.is_float or sig.scale != 1 or sig.offset % 1 else round(value)


class _FixedStartASCWriter:
    """python-can's ASC writer with a given start time (date header and time origin)."""

    def __new__(cls, file: Any, *, channel: int, start_s: float) -> Any:
        import can

        class Writer(can.ASCWriter):
            def _format_header_datetime(self, when: dt.datetime | None) -> str:
                return str(super()._format_header_datetime(dt.datetime.fromtimestamp(start_s)))

        w = Writer(file, channel=channel)
        w.started = w.last_timestamp = start_s
        w.file.write(f"Begin Triggerblock {w._format_header_datetime(None)}\n")
        w.header_written = True
        w.log_event("Start of measurement")
        return w


def write_can_log(
    path: str | Path,
    streams: Mapping[str, MessageStream],
    dbc_path: str | Path,
    *,
    channel: int = 1,
) -> None:
    """Encode ``/can/<Message>`` streams with the DBC and write a BLF or ASC log by suffix.

    Each row of each stream is one frame at its ``log_time_ns`` [ns]; frames are written in
    time order (ties in the order of ``streams``). The log's start is the first frame's time
    cut to the millisecond (BLF and ASC headers hold milliseconds; ASC's in local time, as
    python-can and Vector's tools write it); a time before 1990 is
    written relative to 0 (BLF then stores no wall-clock start). The file appears whole or
    not at all.

    Raises
    ------
    RecordingError
        A topic that names no DBC message, a missing signal, a value out of its DBC range,
        an unknown suffix, or a bad DBC.
    """
    import can

    p = Path(path)
    fmt = SUFFIXES.get(p.suffix.lower())
    if fmt is None:
        raise RecordingError(f"write_can_log: {p}: suffix must be one of {sorted(SUFFIXES)}")
    db = load_dbc(dbc_path)
    rows = _encode_frames(streams, db, dbc_path)
    t0_ns = rows[0][0] if rows else 0
    lo, hi = PLAUSIBLE_EPOCH_S
    start_s = math.floor(t0_ns / 1e6) / 1e3 if lo <= t0_ns / 1e9 < hi else 0.0
    with atomic_path(p, durable=False, mode=NEW_FILE_MODE) as tmp:
        writer: Any
        if fmt == "blf":
            writer = can.BLFWriter(tmp, channel=channel)
            writer.start_timestamp = start_s
        else:
            writer = _FixedStartASCWriter(tmp, channel=channel, start_s=start_s)
        try:
            for t_ns, _, msg, payload in rows:
                writer.on_message_received(
                    can.Message(
                        timestamp=t_ns / 1e9,
                        arbitration_id=int(msg.frame_id),
                        is_extended_id=bool(msg.is_extended_frame),
                        is_fd=bool(msg.is_fd),
                        dlc=len(payload),
                        data=payload,
                        channel=channel - 1,
                    )
                )
        finally:
            writer.stop()
