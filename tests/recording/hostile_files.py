"""Hostile recordings built byte by byte: MCAP records with ``struct``, zstd frames with
``zstandard``, bz2 chunks of ROS 1 bags with the standard library.

Every builder writes a small file (kilobytes to a few megabytes) whose declared or actual
decompressed size is far larger, or whose length fields lie.
"""

from __future__ import annotations

import bz2
import struct
from pathlib import Path

import zstandard

MAGIC = b"\x89MCAP0\r\n"
MIB = 1 << 20
GIB = 1 << 30


def _string(s: str) -> bytes:
    raw = s.encode()
    return struct.pack("<I", len(raw)) + raw


def record(op: int, body: bytes) -> bytes:
    """One MCAP record: opcode, u64 length, body."""
    return struct.pack("<BQ", op, len(body)) + body


def header() -> bytes:
    """An MCAP Header record (profile ``ros2``)."""
    return record(0x01, _string("ros2") + _string("hostile"))


def footer() -> bytes:
    """A Footer record without a summary section."""
    return record(0x02, struct.pack("<QQI", 0, 0, 0))


def chunk(data: bytes, *, uncompressed_size: int, compression: str = "", crc: int = 0) -> bytes:
    """A Chunk record holding ``data`` (already compressed) that declares ``uncompressed_size``."""
    body = struct.pack("<QQQI", 0, 0, uncompressed_size, crc) + _string(compression)
    return record(0x06, body + struct.pack("<Q", len(data)) + data)


def mcap(*records: bytes) -> bytes:
    """A whole MCAP file: magic, header, the records, footer, magic."""
    return MAGIC + header() + b"".join(records) + footer() + MAGIC


def overflow_mcap(path: Path) -> Path:
    """A chunk (CRC 0, uncompressed) holding one record that declares 2**63-1 bytes."""
    inner = struct.pack("<BQ", 0x05, 2**63 - 1) + bytes(22)
    path.write_bytes(mcap(chunk(inner, uncompressed_size=len(inner))))
    return path


def many_chunks_bomb(path: Path, n_chunks: int = 20_000, each: int = 64 * 1024) -> Path:
    """Many small zstd chunks of zeros, each expanding to ``each`` bytes."""
    frame = zstandard.ZstdCompressor(level=19).compress(bytes(each))
    one = chunk(frame, uncompressed_size=each, compression="zstd")
    path.write_bytes(mcap(*([one] * n_chunks)))
    return path


def big_chunk_bomb(path: Path, size: int = GIB, *, pad: bool = True) -> Path:
    """One zstd chunk of ``size`` zero bytes; with ``pad``, padded after its frame to
    ``size / 230`` bytes on disk (a ratio that passes a per-chunk plausibility check of
    256:1), else a few tens of kilobytes."""
    cctx = zstandard.ZstdCompressor(level=1)
    block = bytes(16 * MIB)
    obj = cctx.compressobj(size=size)
    parts = [obj.compress(block) for _ in range(size // len(block))]
    frame = b"".join(parts) + obj.flush()
    if pad:
        frame += bytes(range(256)) * (size // 230 // 256)  # after the frame: never decoded
    path.write_bytes(mcap(chunk(frame, uncompressed_size=size, compression="zstd")))
    return path


def lying_chunk_bomb(path: Path, size: int = GIB) -> Path:
    """One zstd chunk that declares 4 KiB and decompresses to ``size`` bytes, with no
    content size in the frame (so only a bounded decompression finds out)."""
    cctx = zstandard.ZstdCompressor(level=3, write_content_size=False)
    block = bytes(16 * MIB)
    obj = cctx.compressobj()
    frame = b"".join(obj.compress(block) for _ in range(size // len(block))) + obj.flush()
    path.write_bytes(mcap(chunk(frame, uncompressed_size=4096, compression="zstd")))
    return path


# --- ROS 1 bags ------------------------------------------------------------------------


def _field(name: str, value: bytes) -> bytes:
    raw = name.encode() + b"=" + value
    return struct.pack("<I", len(raw)) + raw


def _bag_record(fields: bytes, data: bytes) -> bytes:
    return struct.pack("<I", len(fields)) + fields + struct.pack("<I", len(data)) + data


def bz2_bag_bomb(path: Path, size: int = 4 * GIB, *, declared: int | None = None) -> Path:
    """A ROS 1 bag whose one bz2 chunk expands to ``size`` zero bytes (a multiple of 16 MiB).

    The chunk header declares ``declared`` bytes (``size`` by default); the bag's index
    points one message of a String connection into the chunk.
    """
    blob = bz2.compress(bytes(16 * MIB), 9) * (size // (16 * MIB))  # concatenated streams
    topic, msgtype = b"/imu", b"std_msgs/String"
    conn_hdr = _field("op", b"\x07") + _field("conn", struct.pack("<I", 0)) + _field("topic", topic)
    conn_data = (
        _field("topic", topic)
        + _field("type", msgtype)
        + _field("md5sum", b"992ce8a1687cec8c8bd883ec73ca41d1")
        + _field("message_definition", b"string data\n")
    )
    conn = _bag_record(conn_hdr, conn_data)
    magic = b"#ROSBAG V2.0\n"
    bag_header_len = 4096
    chunk_pos = len(magic) + bag_header_len
    said = min(declared if declared is not None else size, 2**32 - 1)
    chunk_hdr = (
        _field("op", b"\x05")
        + _field("compression", b"bz2")
        + _field("size", struct.pack("<I", said))
    )
    chunk_rec = _bag_record(chunk_hdr, blob)
    idx_hdr = (
        _field("op", b"\x04")
        + _field("ver", struct.pack("<I", 1))
        + _field("conn", struct.pack("<I", 0))
        + _field("count", struct.pack("<I", 1))
    )
    idx = _bag_record(idx_hdr, struct.pack("<III", 1, 0, 0))
    index_pos = chunk_pos + len(chunk_rec) + len(idx)
    info_hdr = (
        _field("op", b"\x06")
        + _field("ver", struct.pack("<I", 1))
        + _field("chunk_pos", struct.pack("<Q", chunk_pos))
        + _field("start_time", struct.pack("<II", 1, 0))
        + _field("end_time", struct.pack("<II", 1, 0))
        + _field("count", struct.pack("<I", 1))
    )
    info = _bag_record(info_hdr, struct.pack("<II", 0, 1))
    bh_fields = (
        _field("op", b"\x03")
        + _field("index_pos", struct.pack("<Q", index_pos))
        + _field("conn_count", struct.pack("<I", 1))
        + _field("chunk_count", struct.pack("<I", 1))
    )
    pad = bag_header_len - 8 - len(bh_fields)
    bag_header = _bag_record(bh_fields, b" " * pad)
    path.write_bytes(magic + bag_header + chunk_rec + idx + conn + info)
    return path
