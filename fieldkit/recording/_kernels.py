"""Compiled hot loop of the MCAP decoder: scanning a decompressed chunk's records.

It runs once per chunk, never per message from Python. (Gathering the payloads is done by
numpy, see :func:`fieldkit.recording.cdr.decode_rows`: row copies through a sliding-window
view beat a compiled byte loop several times over.)
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray

OP_MESSAGE = 0x05
"""MCAP opcode of a Message record."""
OP_INVALID = 0x00
"""The opcode MCAP reserves as invalid: a run of zero bytes is damage, not records."""
MESSAGE_PREFIX = 22
"""Bytes of a Message record body before its data: channel id (u16), sequence (u32),
log time (u64), publish time (u64)."""


@njit(cache=True)
def _u64(buf: NDArray[np.uint8], pos: int) -> int:
    value: int = 0
    for k in range(8):
        value |= int(buf[pos + k]) << (8 * k)
    return value


@njit(cache=True)
def scan_records(
    buf: NDArray[np.uint8],
) -> tuple[
    NDArray[np.uint8],
    NDArray[np.int64],
    NDArray[np.int64],
    NDArray[np.int64],
    NDArray[np.int64],
    NDArray[np.int64],
    int,
]:
    """Scan the record stream of a decompressed MCAP chunk.

    Returns
    -------
    opcode, body_start, body_len
        One entry per complete record (body offsets into ``buf`` [bytes]).
    channel_id, log_time_ns, publish_time_ns
        For Message records, else -1 / 0 / 0.
    end
        Offset where the last complete record ends; ``< len(buf)`` when the stream is cut
        mid-record (a truncated chunk), a length field runs past the buffer, or a record
        has the invalid opcode 0x00.
    """
    n = buf.shape[0]
    count = 0
    pos = 0
    # Every length is compared with the bytes left (never ``pos + length``, which a
    # length near 2**63 overflows) before it moves ``pos``.
    while n - pos >= 9:
        length = _u64(buf, pos + 1)  # >= 2**63 reads as negative
        if length < 0 or length > n - pos - 9 or buf[pos] == OP_INVALID:
            break
        count += 1
        pos += 9 + length
    opcode = np.empty(count, dtype=np.uint8)
    start = np.empty(count, dtype=np.int64)
    size = np.empty(count, dtype=np.int64)
    channel = np.full(count, -1, dtype=np.int64)
    log_time = np.zeros(count, dtype=np.int64)
    pub_time = np.zeros(count, dtype=np.int64)
    pos = 0
    for i in range(count):
        op = buf[pos]
        length = _u64(buf, pos + 1)
        opcode[i] = op
        start[i] = pos + 9
        size[i] = length
        if op == OP_MESSAGE and length >= MESSAGE_PREFIX:
            b = pos + 9
            channel[i] = np.int64(buf[b]) | (np.int64(buf[b + 1]) << 8)
            log_time[i] = _u64(buf, b + 6)
            pub_time[i] = _u64(buf, b + 14)
        pos += 9 + length
    return opcode, start, size, channel, log_time, pub_time, pos
