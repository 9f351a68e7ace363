"""Writing MCAP files with the message records built by numpy, not one Python call each.

Every topic's payloads are one byte matrix already
(:func:`fieldkit.recording.codec.encode_stream`), so the Message records of a whole run are
laid out at once (a header row per message and its payload, scattered into one buffer in
log-time order by a compiled loop) and cut into chunks. Everything else is written with
mcap's own record classes, in the layout :class:`mcap.writer.Writer` produces. Design:
``docs/recording.md``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from typing import IO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from numba import njit
from numpy.typing import NDArray

MAGIC = b"\x89MCAP0\r\n"
"""The 8 bytes an MCAP file starts (and ends) with."""
_HEAD = np.dtype(
    [("op", "u1"), ("len", "<u8"), ("chan", "<u2"), ("seq", "<u4"), ("log", "<u8"), ("pub", "<u8")]
)
"""A Message record up to its data: 31 bytes, packed."""


@njit(cache=True)
def _scatter(
    out: NDArray[np.uint8],
    heads: NDArray[np.uint8],
    payload: NDArray[np.uint8],
    dest: NDArray[np.int64],
) -> None:  # pragma: no cover - compiled
    """Copy row ``i`` of ``heads`` then of ``payload`` to ``out[dest[i]:]``."""
    h = heads.shape[1]
    w = payload.shape[1]
    for i in range(dest.shape[0]):
        d = dest[i]
        for k in range(h):
            out[d + k] = heads[i, k]
        d += h
        for k in range(w):
            out[d + k] = payload[i, k]


def _compress(data: bytes, compression: str) -> bytes:
    if compression == "zstd":
        import zstandard

        return bytes(zstandard.compress(data))
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return bytes(lz4.frame.compress(data))
    return data


def write_mcap_file(
    fh: IO[bytes],
    *,
    library: str,
    metadata: Sequence[tuple[str, dict[str, str]]],
    attachments: Sequence[tuple[str, str, bytes, int]],
    schemas: Sequence[tuple[str, bytes]],
    channels: Sequence[tuple[str, int]],
    groups: Sequence[tuple[int, NDArray[np.int64], NDArray[np.uint8]]],
    compression: str,
    chunk_size: int,
    channel_metadata: Sequence[dict[str, str]] | None = None,
) -> None:
    """Write a complete MCAP file (profile ``ros2``, ``cdr`` messages, ``ros2msg`` schemas).

    Parameters
    ----------
    fh
        Binary file open for writing.
    library
        The Header record's library string.
    metadata
        ``(name, string map)`` metadata records, written before the messages.
    attachments
        ``(name, media type, data, log time [ns])``, written before the messages.
    schemas
        ``(name, ros2msg text)``; schema ids are 1, 2, ... in this order.
    channels
        ``(topic, schema index into schemas)``; channel ids are 0, 1, ... in this order.
    groups
        Messages as ``(channel id, log times [ns] (n,), payloads (n, size) bytes)``; a
        channel may have several groups (payloads of different sizes). Sequence numbers
        count each channel's messages in log-time order.
    compression
        ``"zstd"``, ``"lz4"`` or ``"none"``.
    chunk_size
        A chunk is closed once its records exceed this many bytes (as mcap's Writer does).
    channel_metadata
        One string map per channel, added to its Channel record (e.g. the value's ``unit``);
        None: none.
    """
    rb = RecordBuilder()

    def flush() -> None:
        fh.write(rb.end())  # type: ignore[no-untyped-call]

    fh.write(MAGIC)
    Header(profile="ros2", library=library).write(rb)
    flush()
    schema_recs = [
        Schema(id=i + 1, name=n, encoding="ros2msg", data=d) for i, (n, d) in enumerate(schemas)
    ]
    chan_recs = [
        Channel(
            id=i,
            topic=t,
            message_encoding="cdr",
            schema_id=s + 1,
            metadata={
                "offered_qos_profiles": "",
                **(channel_metadata[i] if channel_metadata is not None else {}),
            },
        )
        for i, (t, s) in enumerate(channels)
    ]
    meta_index: list[MetadataIndex] = []
    for name, mdata in metadata:
        offset = fh.tell()
        Metadata(name=name, metadata=dict(mdata)).write(rb)
        meta_index.append(MetadataIndex(offset=offset, length=rb.count, name=name))
        flush()
    att_index: list[AttachmentIndex] = []
    for name, media, adata, log_time in attachments:
        offset = fh.tell()
        Attachment(
            create_time=log_time, log_time=log_time, name=name, media_type=media, data=adata
        ).write(rb)
        att_index.append(
            AttachmentIndex(
                offset=offset,
                length=rb.count,
                log_time=log_time,
                create_time=log_time,
                data_size=len(adata),
                name=name,
                media_type=media,
            )
        )
        flush()
    for sc in (*schema_recs, *chan_recs):
        sc.write(rb)
    flush()

    # --- all Message records, in log-time order (stable across groups) -----------------
    sizes_g = [len(t) for _, t, _ in groups]
    if groups:
        log = np.concatenate([t for _, t, _ in groups]).astype(np.int64)
        chan = np.concatenate(
            [np.full(n, c, np.int64) for (c, _, _), n in zip(groups, sizes_g, strict=True)]
        )
        width = np.concatenate(
            [np.full(n, p.shape[1], np.int64) for (_, _, p), n in zip(groups, sizes_g, strict=True)]
        )
    else:
        log = chan = width = np.zeros(0, np.int64)
    order = np.argsort(log, kind="stable")
    size = 31 + width[order]
    dest_sorted = np.concatenate([[0], np.cumsum(size)[:-1]]).astype(np.int64)
    dest = np.empty_like(dest_sorted)
    dest[order] = dest_sorted
    seq_sorted = np.zeros(len(order), np.int64)
    chan_sorted = chan[order]
    counts = {int(c): int((chan == c).sum()) for c in np.unique(chan)}
    for c in counts:
        mask = chan_sorted == c
        seq_sorted[mask] = np.arange(int(mask.sum()))
    seq = np.empty_like(seq_sorted)
    seq[order] = seq_sorted
    out = np.empty(int(size.sum()), dtype=np.uint8)
    first = 0
    for (c, t, p), n in zip(groups, sizes_g, strict=True):
        heads = np.zeros(n, dtype=_HEAD)
        heads["op"] = Opcode.MESSAGE
        heads["len"] = 22 + p.shape[1]
        heads["chan"] = c
        heads["seq"] = seq[first : first + n]
        heads["log"] = t
        heads["pub"] = t
        _scatter(
            out,
            heads.view(np.uint8).reshape(n, 31),
            np.ascontiguousarray(p),
            dest[first : first + n],
        )
        first += n

    # --- chunks: close one once its records pass chunk_size ----------------------------
    ends = np.cumsum(size)
    chunk_index: list[ChunkIndex] = []
    start = 0
    k0 = 0
    while k0 < len(order):
        # first message after which the chunk's byte count exceeds chunk_size
        k1 = int(np.searchsorted(ends, start + chunk_size, side="right")) + 1
        k1 = min(max(k1, k0 + 1), len(order))
        stop = int(ends[k1 - 1])
        raw = out[start:stop].tobytes()
        members = order[k0:k1]
        t_chunk = log[members]
        comp = _compress(raw, compression)
        chunk = Chunk(
            compression="" if compression == "none" else compression,
            data=comp,
            message_start_time=int(t_chunk.min()),
            message_end_time=int(t_chunk.max()),
            uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_start = fh.tell()
        chunk.write(rb)
        chunk_length = rb.count
        flush()
        index_start = fh.tell()
        offsets: dict[int, int] = {}
        rel = dest_sorted[k0:k1] - start
        mchan = chan[members]
        parts = []
        pos = 0
        for c in np.unique(mchan):
            sel = mchan == c
            pairs = np.empty((int(sel.sum()), 2), dtype="<u8")
            pairs[:, 0] = t_chunk[sel]
            pairs[:, 1] = rel[sel]
            body = struct.pack("<HI", int(c), pairs.nbytes) + pairs.tobytes()
            offsets[int(c)] = index_start + pos
            mi = struct.pack("<BQ", Opcode.MESSAGE_INDEX, len(body)) + body
            parts.append(mi)
            pos += len(mi)
        fh.write(b"".join(parts))
        chunk_index.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=pos,
                compression=chunk.compression,
                compressed_size=len(comp),
                uncompressed_size=len(raw),
            )
        )
        start, k0 = stop, k1

    DataEnd(data_section_crc=0).write(rb)
    flush()

    # --- summary -------------------------------------------------------------------------
    summary_start = fh.tell()
    sb = RecordBuilder()
    offsets_list: list[SummaryOffset] = []

    def add_group(opcode: int, records: Sequence[object]) -> None:
        begin = sb.count
        for r in records:
            r.write(sb)  # type: ignore[attr-defined]
        offsets_list.append(
            SummaryOffset(
                group_opcode=opcode,
                group_start=summary_start + begin,
                group_length=sb.count - begin,
            )
        )

    stats = Statistics(
        attachment_count=len(attachments),
        channel_count=len(chan_recs),
        channel_message_counts=counts,
        chunk_count=len(chunk_index),
        message_count=len(log),
        message_end_time=int(log.max()) if len(log) else 0,
        message_start_time=int(log.min()) if len(log) else 0,
        metadata_count=len(metadata),
        schema_count=len(schema_recs),
    )
    add_group(Opcode.SCHEMA, schema_recs)
    add_group(Opcode.CHANNEL, chan_recs)
    add_group(Opcode.STATISTICS, [stats])
    add_group(Opcode.CHUNK_INDEX, chunk_index)
    add_group(Opcode.ATTACHMENT_INDEX, att_index)
    add_group(Opcode.METADATA_INDEX, meta_index)
    offset_start = summary_start + sb.count
    for g in offsets_list:
        g.write(sb)
    summary = sb.end()  # type: ignore[no-untyped-call]
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), crc)
    fh.write(summary)
    Footer(summary_start=summary_start, summary_offset_start=offset_start, summary_crc=crc).write(
        rb
    )
    flush()
    fh.write(MAGIC)
