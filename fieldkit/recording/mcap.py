"""MCAP recordings: ROS 2 CDR messages, embedded ``ros2msg`` schemas, zstd/lz4 chunks.

:func:`write_mcap` writes the header, the ``run`` metadata and the calibration attachment
first (a truncated file keeps them), then the message chunks in log-time order, then the
summary (``recordings/README.md``). :func:`read_mcap` walks the records with mcap's
stream reader but decodes each chunk itself, one vectorised CDR decode per topic
(:mod:`fieldkit.recording.cdr`). A cut file yields its readable part; a damaged record
resumes the walk at the next chunk the summary lists; every length and offset is checked
against the bytes left, and every chunk's size is claimed from the
:class:`~fieldkit.recording.budget.Budget` before it is decompressed. Design:
``docs/recording.md``.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from numpy.typing import NDArray
from rosbags.typesys.store import Typestore

from fieldkit._version import __version__
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_path
from fieldkit.core.errors import CalibrationError, RecordingError
from fieldkit.recording import budget, codec, schemas
from fieldkit.recording._kernels import MESSAGE_PREFIX, OP_MESSAGE, scan_records
from fieldkit.recording.mcap_writer import MAGIC, write_mcap_file
from fieldkit.recording.model import (
    RUN_METADATA_NAME,
    ReadProblem,
    Recording,
    Stream,
    Truncation,
    decode_metadata,
    encode_metadata,
)
from fieldkit.sensors.calibration import ATTACHMENT_NAME, MEDIA_TYPE, Calibration

_OP_SCHEMA = 0x03
_OP_CHANNEL = 0x04
_COMPRESSION = ("zstd", "lz4", "none")


def write_mcap(
    rec: Recording,
    path: str | Path,
    *,
    compression: str = "zstd",
    chunk_size: int = 1 << 20,
) -> None:
    """Write ``rec`` as an MCAP file (written to a temporary name, then renamed).

    Parameters
    ----------
    rec
        The recording.
    path
        Target file; an existing file is replaced atomically.
    compression
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
    chunk_size
        Uncompressed chunk size [bytes] before a chunk is closed.
    """
    if compression not in _COMPRESSION:
        raise RecordingError(
            f"{path}: unknown MCAP compression {compression!r}; use one of {sorted(_COMPRESSION)}"
        )
    store = schemas.ros2_typestore()
    target = Path(path)
    topics = list(rec.streams)
    msgtypes = list(dict.fromkeys(rec.streams[t].msgtype for t in topics))
    groups: list[tuple[int, NDArray[np.int64], NDArray[np.uint8]]] = []
    first = None
    for cid, topic in enumerate(topics):
        log, parts = codec.encode_groups(store, rec.streams[topic])
        if len(log):
            first = int(log.min()) if first is None else min(first, int(log.min()))
        groups.extend((cid, log[idx], matrix) for idx, matrix in parts)
    attachments = []
    if rec.calibration is not None:
        # create time = log time = first message: same recording, same bytes
        attachments.append(
            (ATTACHMENT_NAME, MEDIA_TYPE, rec.calibration.to_json().encode(), first or 0)
        )
    with atomic_path(target, durable=False, mode=NEW_FILE_MODE) as tmp, tmp.open("wb") as fh:
        write_mcap_file(
            fh,
            library=f"fieldkit {__version__}",
            metadata=[(RUN_METADATA_NAME, encode_metadata(rec.metadata))],
            attachments=attachments,
            schemas=[(m, schemas.ros2_msgdef(m).encode()) for m in msgtypes],
            channels=[(t, msgtypes.index(rec.streams[t].msgtype)) for t in topics],
            groups=groups,
            compression=compression,
            chunk_size=chunk_size,
        )


@dataclass
class _TopicParts:
    """Message positions of one channel, per decompressed chunk."""

    chunks: list[int] = field(default_factory=list)
    starts: list[NDArray[np.int64]] = field(default_factory=list)
    lengths: list[NDArray[np.int64]] = field(default_factory=list)
    log_times: list[NDArray[np.int64]] = field(default_factory=list)
    loose: list[tuple[int, bytes]] = field(default_factory=list)
    """Unchunked messages (log time, payload)."""


@dataclass
class _State:
    source: str
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    pending: list[tuple[int, _ChunkView]] = field(default_factory=list)
    """Chunks found by the record walk (file offset, chunk), decoded afterwards."""
    big: NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, np.uint8))
    """All chunks decompressed, back to back."""
    bases: list[int] = field(default_factory=list)
    """Offset in ``big`` of each decoded chunk (indexed by ``_TopicParts.chunks``)."""
    parts: dict[int, _TopicParts] = field(default_factory=dict)
    metadata: dict[str, str] | None = None
    calibration: Calibration | None = None
    problems: list[ReadProblem] = field(default_factory=list)
    truncated: Truncation | None = None
    last_log_ns: int | None = None
    footer: bool = False
    limit: budget.Budget | None = None
    """The file's decompression budget; None: unbounded (the writer's own checks)."""
    summary: _Summary | None = None
    """The summary section, read when a damaged record needs it to resume."""

    def problem(self, what: str, where: str = "", topic: str = "") -> None:
        self.problems.append(ReadProblem(self.source, topic, what, where))


@dataclass(frozen=True)
class _ChunkView:
    """A Chunk record's fields with its data as a view into the file (no copy)."""

    message_start_time: int
    message_end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    data: memoryview

    @classmethod
    def parse(cls, body: memoryview) -> _ChunkView:
        """Parse a Chunk record body (layout as :meth:`mcap.records.Chunk.read`).

        The data may be shorter than declared (a file cut inside the chunk).
        """
        head = struct.unpack_from("<QQQII", body, 0)
        clen = head[4]
        if clen > len(body) - 40:
            raise ValueError(f"compression name of {clen} bytes runs past the record")
        comp = bytes(body[32 : 32 + clen]).decode("utf-8")
        (dlen,) = struct.unpack_from("<Q", body, 32 + clen)
        start = 40 + clen
        return cls(head[0], head[1], head[2], head[3], comp, body[start : start + dlen])


_MAX_CHUNK = 1 << 30
"""Largest uncompressed chunk fieldkit accepts [bytes]; a larger size is a damaged header."""


def _declared_size(chunk: _ChunkView) -> int | None:
    """The chunk's uncompressed size if plausible, else None (a damaged header)."""
    size = chunk.uncompressed_size
    if chunk.compression == "":  # larger than its data only when the file is cut
        return size if len(chunk.data) <= size <= max(len(chunk.data), _MAX_CHUNK) else None
    # zstd and lz4 expand at most ~255x; beyond that the size field is damaged
    if size > _MAX_CHUNK or size > 256 * len(chunk.data) + 65536:
        return None
    return size


def _decompress_into(chunk: _ChunkView, out: NDArray[np.uint8]) -> tuple[int, bool]:
    """Decompress a chunk into ``out`` (its declared size); returns (bytes written, complete).

    Partial input (a file cut inside the chunk) gives the complete compressed blocks'
    output.
    """
    n_out = len(out)
    if chunk.compression == "":
        n = min(len(chunk.data), n_out)
        out[:n] = np.frombuffer(chunk.data[:n], dtype=np.uint8)
        return n, n == n_out
    if chunk.compression == "zstd":
        import zstandard  # a dependency of mcap; imported where needed

        reader = zstandard.ZstdDecompressor().stream_reader(chunk.data)
        view = memoryview(out)  # type: ignore[arg-type]
        n = 0
        try:
            while n < n_out:
                k = reader.readinto(view[n:])
                if k == 0:
                    break
                n += k
        except zstandard.ZstdError:
            return n, False
        return n, n == n_out and not reader.read(1)
    if chunk.compression == "lz4":
        # bounded: one byte beyond the declared size shows the chunk does not fit it;
        # a cut frame gives its complete blocks
        data = budget.DECOMPRESSORS["lz4"](chunk.data, n_out)
        n = min(len(data), n_out)
        out[:n] = np.frombuffer(data, dtype=np.uint8, count=n)
        return n, len(data) == n_out
    raise RecordingError(f"unsupported chunk compression {chunk.compression!r}")


def _decode_chunks(state: _State) -> None:
    """Decompress every chunk into one buffer, check CRCs, index the messages.

    Every declared size is claimed from the file's budget before anything is allocated.
    """
    sizes: list[int] = []
    for offset, chunk in state.pending:
        size = _declared_size(chunk)
        if size is None:
            state.problem(
                f"the chunk header is damaged (declares {chunk.uncompressed_size} bytes); "
                "its messages are skipped",
                f"chunk at byte {offset}",
            )
        elif state.limit is not None:
            state.limit.claim(size, f"the chunk at byte {offset}")
        sizes.append(size or 0)
    state.big = np.empty(sum(sizes), dtype=np.uint8)
    base = 0
    for (offset, chunk), size in zip(state.pending, sizes, strict=True):
        if size:
            _read_chunk(state, chunk, offset, base, size)
        base += size
    state.pending.clear()


def _read_chunk(state: _State, chunk: _ChunkView, offset: int, base: int, size: int) -> None:
    where = f"chunk at byte {offset}"
    region = state.big[base : base + size]
    try:
        n, complete = _decompress_into(chunk, region)
    except RecordingError as err:
        state.problem(f"{err}; the chunk's messages are skipped", where)
        return
    except Exception as err:  # zstandard / lz4 errors: damaged data
        state.problem(f"the chunk does not decompress ({err}); its messages are skipped", where)
        return
    buf = region[:n]
    if complete and chunk.uncompressed_crc != 0 and zlib.crc32(buf.data) != chunk.uncompressed_crc:
        state.problem(
            "the chunk fails its CRC check (the file is damaged); its messages "
            f"(log times {chunk.message_start_time}..{chunk.message_end_time} ns) are skipped",
            where,
        )
        return
    opcode, start, rsize, chan, log, _pub, end = scan_records(buf)
    if not complete:
        state.truncated = Truncation(
            byte_offset=offset,
            log_time_ns=None,
            what=f"cut inside a chunk: {end} of {chunk.uncompressed_size} bytes readable",
        )
    elif end < len(buf):
        left = len(buf) - end
        length = int.from_bytes(buf[end + 1 : end + 9].tobytes(), "little") if left >= 9 else 0
        why = (
            "has the invalid opcode 0x00"
            if left >= 9 and buf[end] == 0
            else f"declares {length} bytes where {max(left - 9, 0)} are left"
        )
        state.problem(
            f"the record at byte {end} of the decompressed chunk {why}; the chunk's "
            f"records from there on ({left} bytes) are skipped",
            where,
        )
    for i in np.flatnonzero((opcode == _OP_SCHEMA) | (opcode == _OP_CHANNEL)):
        body = buf[int(start[i]) : int(start[i] + rsize[i])].tobytes()
        _meta_record(state, int(opcode[i]), body, where)
    is_msg = opcode == OP_MESSAGE
    if not is_msg.any():
        return
    idx = len(state.bases)
    state.bases.append(base)
    mchan = chan[is_msg]
    for cid in np.unique(mchan):
        sel = np.flatnonzero(is_msg)[mchan == cid]
        parts = state.parts.setdefault(int(cid), _TopicParts())
        parts.chunks.append(idx)
        parts.starts.append(start[sel] + MESSAGE_PREFIX)
        parts.lengths.append(rsize[sel] - MESSAGE_PREFIX)
        parts.log_times.append(log[sel])
    last = int(log[is_msg].max())
    state.last_log_ns = last if state.last_log_ns is None else max(state.last_log_ns, last)


def _meta_record(state: _State, op: int, body: bytes, where: str) -> None:
    try:
        stream = ReadDataStream(io.BytesIO(body))
        if op == _OP_SCHEMA:
            s = Schema.read(stream)
            state.schemas[s.id] = s
        else:
            c = Channel.read(stream)
            state.channels[c.id] = c
    except (McapError, UnicodeDecodeError, ValueError) as err:
        state.problem(f"a schema or channel record is damaged ({err})", where)


def _record(state: _State, record: Any, data: bytes, start: int, end: int) -> None:
    if isinstance(record, Header):
        if record.profile not in ("ros2", ""):
            state.problem(f"MCAP profile is {record.profile!r}, not 'ros2'; decoding as CDR")
    elif isinstance(record, Schema):
        state.schemas[record.id] = record
    elif isinstance(record, Channel):
        state.channels[record.id] = record
    elif isinstance(record, _ChunkView):
        state.pending.append((start, record))
    elif isinstance(record, Message):
        parts = state.parts.setdefault(record.channel_id, _TopicParts())
        parts.loose.append((record.log_time, bytes(record.data)))
        state.last_log_ns = record.log_time
    elif isinstance(record, Metadata) and record.name == RUN_METADATA_NAME:
        state.metadata = dict(record.metadata)
    elif isinstance(record, Attachment) and record.name == ATTACHMENT_NAME:
        crc = int.from_bytes(data[end - 4 : end], "little")
        if crc != 0 and zlib.crc32(data[start + 9 : end - 4]) != crc:
            state.problem(
                "the calibration attachment fails its CRC check; it is ignored", f"byte {start}"
            )
            return
        try:
            state.calibration = Calibration.from_json(record.data, source=state.source)
        except CalibrationError as err:
            state.problem(f"the calibration attachment is unusable: {err}", f"byte {start}")
    elif isinstance(record, Footer):
        state.footer = True


_READERS: dict[int, Any] = {
    Opcode.HEADER: Header.read,
    Opcode.FOOTER: Footer.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.MESSAGE: None,  # needs the record length
    Opcode.CHUNK: None,  # parsed without copying its data: _ChunkView
    Opcode.METADATA: Metadata.read,
    Opcode.ATTACHMENT: Attachment.read,
}
"""Top-level records fieldkit reads; indexes and summary records are skipped unparsed."""


_FOOTER_LEN = 29
"""Bytes of a Footer record: opcode, length, summary start, summary offset start, CRC."""
_OP_CHUNK_INDEX = 0x08
_RESYNC = 64
"""How far [bytes] a record listed in the summary is looked for around its listed offset
(bytes inserted into or deleted from the file before it shift it)."""


@dataclass
class _Summary:
    """What the summary section lists: chunk records, schemas and channels."""

    chunks: list[tuple[int, int, int, int]] = field(default_factory=list)
    """(start offset, record length [bytes], first and last log time [ns]) per chunk."""
    shift: int = 0
    """Bytes by which the summary lies after the offset the footer gives."""
    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)


def _walks_to(data: bytes, pos: int, stop: int) -> bool:
    """True when records from ``pos`` end exactly at ``stop`` (by their length prefixes)."""
    while stop - pos >= 9:
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        if length > stop - pos - 9:
            return False
        pos += 9 + length
    return pos == stop


def _read_summary(data: bytes) -> _Summary | None:
    """The summary section found through the footer, None when there is none intact."""
    n = len(data)
    fpos = n - len(MAGIC) - _FOOTER_LEN
    if fpos < len(MAGIC) or not data.endswith(MAGIC) or data[fpos] != Opcode.FOOTER:
        return None
    (summary_start,) = struct.unpack_from("<Q", data, fpos + 9)
    if summary_start == 0 or summary_start > fpos:
        return None
    shift = next(
        (
            d
            for d in sorted(range(-_RESYNC, _RESYNC + 1), key=abs)
            if len(MAGIC) <= summary_start + d < fpos and _walks_to(data, summary_start + d, fpos)
        ),
        None,
    )
    if shift is None:
        return None
    out = _Summary(shift=shift)
    pos = summary_start + shift
    while pos < fpos:
        op = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        body = data[pos + 9 : pos + 9 + length]
        try:
            if op == _OP_CHUNK_INDEX and length >= 32:
                t0, t1, offset, clen = (int(v) for v in struct.unpack_from("<QQQQ", body, 0))
                out.chunks.append((offset, clen, t0, t1))
            elif op == Opcode.SCHEMA:
                out.schemas.append(Schema.read(ReadDataStream(io.BytesIO(body))))
            elif op == Opcode.CHANNEL:
                out.channels.append(Channel.read(ReadDataStream(io.BytesIO(body))))
        except (McapError, struct.error, UnicodeDecodeError, ValueError):
            pass  # a damaged summary record: the others still help
        pos += 9 + length
    return out


def _chunk_at(data: bytes, offset: int, record_len: int, t0: int) -> bool:
    """True when a Chunk record of ``record_len`` bytes starting at log time ``t0`` lies at
    ``offset``."""
    if not len(MAGIC) <= offset or record_len < 9 + 40 or record_len > len(data) - offset:
        return False
    return (
        data[offset] == Opcode.CHUNK
        and int.from_bytes(data[offset + 1 : offset + 9], "little") == record_len - 9
        and int.from_bytes(data[offset + 9 : offset + 17], "little") == t0
    )


def _resume(state: _State, data: bytes, pos: int, what: str) -> int | None:
    """Where the walk goes on after damage at ``pos``: the next intact chunk the summary
    lists, found at its offset or shifted by a few bytes; None when there is none."""
    if state.summary is None:
        state.summary = _read_summary(data) or _Summary()
        known_s = set(state.schemas)
        known_c = set(state.channels)
        state.schemas.update({s.id: s for s in state.summary.schemas if s.id not in known_s})
        state.channels.update({c.id: c for c in state.summary.channels if c.id not in known_c})
    lost = [c for c in state.summary.chunks if c[0] <= pos < c[0] + c[1]]
    span = f" (log times {lost[0][2]}..{lost[0][3]} ns)" if lost else ""
    reach = _RESYNC + abs(state.summary.shift)
    deltas: list[int] = [0, state.summary.shift, *range(-_RESYNC, _RESYNC + 1)]
    for offset, record_len, t0, _t1 in sorted(state.summary.chunks):
        if offset + reach <= pos:
            continue
        for d in deltas:
            at: int = offset + d
            if at > pos and _chunk_at(data, at, record_len, t0):
                state.problem(
                    f"{what}; the records from there to byte {at} are lost{span}, the walk "
                    "resumes at the next chunk the summary's chunk index lists",
                    f"byte {pos}",
                )
                return at
    return None


def _scan_file(state: _State, data: bytes) -> None:
    """Walk the top-level records; parse the ones that matter with mcap's record classes.

    mcap's ``StreamReader`` parses every message-index record, which costs more than
    decoding the messages themselves; this walk jumps over them by their length prefix.
    A damaged record sends the walk on to the next chunk the summary lists (see
    :func:`_resume`); without one, the file is read up to the damage.
    """
    n = len(data)
    view = memoryview(data)
    pos = len(MAGIC)

    def damaged(at: int, what: str) -> int | None:
        nxt = _resume(state, data, at, what)
        if nxt is None:
            state.truncated = Truncation(at, None, what)
        return nxt

    while pos < n:
        if n - pos < 9:
            state.truncated = Truncation(pos, None, "the file ends inside a record header")
            return
        op = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        end = pos + 9 + length  # Python integers: no overflow
        cut = length > n - pos - 9
        intact_end = cut and _read_summary(data) is not None  # a lying length, not a cut
        if cut and (op != Opcode.CHUNK or intact_end):
            what = (
                f"a damaged {_op_name(op)} record (its length of {length} bytes runs past "
                "the end of the file)"
                if intact_end
                else "the file ends inside a record"
            )
            nxt = damaged(pos, what)
            if nxt is None:
                return
            pos = nxt
            continue
        if op in _READERS:
            body = view[pos + 9 : min(end, n)]
            try:
                if op == Opcode.CHUNK:
                    record: Any = _ChunkView.parse(body)
                else:
                    stream = ReadDataStream(io.BytesIO(body))
                    record = (
                        Message.read(stream, length)
                        if op == Opcode.MESSAGE
                        else _READERS[op](stream)
                    )
            except Exception as err:
                # The boundary with the mcap library: a damaged record raises McapError,
                # struct.error, UnicodeDecodeError ... Keep what was read, say where.
                nxt = damaged(
                    pos, f"a damaged {_op_name(op)} record ({type(err).__name__}: {err!s:.80})"
                )
                if nxt is None:
                    return
                pos = nxt
                continue
            _record(state, record, data, pos, end)
            if isinstance(record, Footer):
                state.footer = True
                return
        elif op == 0 or 0x0F < op < 0x80:  # 0x80-0xFF: private records, skipped
            nxt = damaged(pos, f"a damaged record (opcode {op:#04x})")
            if nxt is None:
                return
            pos = nxt
            continue
        if cut:
            if state.truncated is None:
                state.truncated = Truncation(pos, None, "the file ends inside a chunk")
            return
        pos = end
    state.truncated = Truncation(pos, None, "the file ends without a footer")


def _op_name(op: int) -> str:
    try:
        return Opcode(op).name
    except ValueError:
        return f"opcode {op:#04x}"


def _topic_payloads(
    state: _State, parts: _TopicParts, big: NDArray[np.uint8], base: NDArray[np.int64]
) -> tuple[NDArray[np.int64], codec.Payloads]:
    if parts.loose and not parts.chunks:
        log = np.array([t for t, _ in parts.loose], dtype=np.int64)
        return log, [p for _, p in parts.loose]
    log = np.concatenate(parts.log_times)
    lengths = np.concatenate(parts.lengths)
    starts = np.concatenate([base[c] + s for c, s in zip(parts.chunks, parts.starts, strict=True)])
    if (lengths == lengths[0]).all() and not parts.loose:
        return log, codec.Rows(big, starts, int(lengths[0]))
    payloads = [big[int(a) : int(a + b)].tobytes() for a, b in zip(starts, lengths, strict=True)]
    payloads.extend(p for _, p in parts.loose)
    log = np.concatenate([log, np.array([t for t, _ in parts.loose], dtype=np.int64)])
    return log, payloads


def _store_for(state: _State) -> Typestore:
    topics: dict[int, list[str]] = {}
    for c in state.channels.values():
        topics.setdefault(c.schema_id, []).append(c.topic)
    return schemas.typestore_for(
        False,
        [
            (s.name, s.data.decode("utf-8", errors="replace"), topics.get(s.id, []))
            for s in state.schemas.values()
            if s.encoding == "ros2msg"
        ],
        lambda topic, what: state.problem(what, topic=topic),
    )


def _streams(state: _State) -> dict[str, Stream]:
    store = _store_for(state)
    out: dict[str, Stream] = {}
    base = np.array(state.bases, dtype=np.int64)
    big = state.big
    for cid, parts in sorted(state.parts.items()):
        chan = state.channels.get(cid)
        if chan is None:
            state.problem(f"messages on channel id {cid}, which has no channel record; skipped")
            continue
        schema = state.schemas.get(chan.schema_id)
        if schema is None or chan.message_encoding != "cdr" or schema.encoding != "ros2msg":
            enc = schema.encoding if schema is not None else "none"
            state.problem(
                f"unknown schema: message encoding {chan.message_encoding!r}, schema "
                f"encoding {enc!r}; fieldkit reads ROS 2 CDR with ros2msg schemas",
                topic=chan.topic,
            )
            continue
        if schema.name not in store.fielddefs:
            if not any(p.topic == chan.topic for p in state.problems):
                state.problem(f"unknown schema {schema.name!r}", topic=chan.topic)
            continue
        log, payloads = _topic_payloads(state, parts, big, base)
        try:
            stream = codec.decode_stream(
                store, chan.topic, schema.name, log, payloads, source=state.source
            )
        except codec.DecodeError as err:
            state.problem(err.reason, topic=chan.topic)
            continue
        out[chan.topic] = stream
        state.problems.extend(codec.check_stamps(stream, state.source))
    return out


def check_chunks(path: Path, limit: budget.Budget) -> None:
    """Claim every chunk's declared size from ``limit`` and check that no chunk expands
    beyond it, decompressing one chunk at a time into a bounded buffer that is dropped.

    For MCAP files another library decompresses afterwards without a bound (the storage of
    a ROS 2 bag): this pass is what bounds it.

    Raises
    ------
    RecordingError
        If the declared sizes exceed the limit, or a chunk expands beyond its size.
    """
    try:
        data = path.read_bytes()
    except OSError as err:
        raise RecordingError(f"{path}: cannot be read: {err}") from err
    n = len(data)
    pos = len(MAGIC) if data.startswith(MAGIC) else n
    view = memoryview(data)
    while n - pos >= 9:
        op = data[pos]
        length = int.from_bytes(data[pos + 1 : pos + 9], "little")
        if length > n - pos - 9:
            return  # the reader reports the cut or damaged record
        if op == Opcode.CHUNK:
            where = f"the chunk at byte {pos}"
            try:
                chunk = _ChunkView.parse(view[pos + 9 : pos + 9 + length])
            except (struct.error, UnicodeDecodeError, ValueError):
                return
            limit.claim(chunk.uncompressed_size, where)
            try:
                budget.decompress(chunk.data, chunk.compression, chunk.uncompressed_size, where)
            except budget.OversizeError as err:
                raise RecordingError(f"{path}: {err}; the file is refused") from err
            except Exception:  # damaged data: the reader says so when it reads the chunk
                pass
        pos += 9 + length


def read_mcap(path: str | Path, *, max_decompressed: int | None = None) -> Recording:
    """Read an MCAP recording (opened read-only, never modified).

    Parameters
    ----------
    path
        The MCAP file.
    max_decompressed
        Limit on the total decompressed size of the file's chunks [bytes]; None:
        :func:`fieldkit.recording.budget.default_limit` of the file's size.

    Raises
    ------
    RecordingError
        If the file is empty, not an MCAP file, holds nothing readable, or its chunks
        declare more than ``max_decompressed`` bytes in all.
    """
    source = str(path)
    try:
        with Path(path).open("rb") as fh:
            data = fh.read()
    except OSError as err:
        raise RecordingError(f"{source}: cannot be read: {err}") from err
    if not data:
        raise RecordingError(f"{source}: the file is empty")
    if not data.startswith(MAGIC):
        raise RecordingError(f"{source}: not an MCAP file (it does not start with the MCAP magic)")
    state = _State(source, limit=budget.Budget.for_file(source, len(data), max_decompressed))
    _scan_file(state, data)
    _decode_chunks(state)
    streams = _streams(state)
    if state.truncated is not None:
        state.truncated = Truncation(
            state.truncated.byte_offset, state.last_log_ns, state.truncated.what
        )
    if not streams and not state.metadata:
        detail = "; ".join(str(p) for p in state.problems) or "no messages"
        raise RecordingError(f"{source}: nothing readable in the file ({detail})")
    # A run record of the wrong shape is an error, as in every format: a run stored
    # under undecodable metadata would carry the wrong index, speed or names.
    meta = decode_metadata(state.metadata or {}, source=source)
    if state.metadata is None:
        state.problem(f"no {RUN_METADATA_NAME!r} metadata record")
    return Recording(
        metadata=dict(meta),
        calibration=state.calibration,
        streams=streams,
        source=source,
        format="mcap",
        problems=state.problems,
        truncated_at=state.truncated,
    )
