"""Streams <-> serialised messages, shared by every ROS-based format (MCAP, ROS 1/2 bags).

Format modules move bytes; this module turns a topic's payloads into a
:class:`~fieldkit.recording.model.MessageStream` or
:class:`~fieldkit.recording.model.AnalogStream` and back, and checks the stamps.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from rosbags.typesys.store import Typestore

from fieldkit.core.errors import RecordingError
from fieldkit.recording import messages, schemas
from fieldkit.recording.cdr import Batch, decode_many, decode_rows, decode_uniform
from fieldkit.recording.model import AnalogStream, MessageStream, ReadProblem, Stream


@dataclass(frozen=True)
class Rows:
    """Same-size payloads lying at ``starts`` in one byte buffer (no copy made)."""

    buf: NDArray[np.uint8]
    starts: NDArray[np.int64]
    """Offset of each payload in ``buf`` [bytes]."""
    width: int
    """Size of every payload [bytes]."""

    def to_list(self) -> list[bytes]:
        """The payloads as separate byte strings (slow path)."""
        return [self.buf[int(a) : int(a) + self.width].tobytes() for a in self.starts]


class DecodeError(RecordingError):
    """A topic's payloads cannot be decoded; ``reason`` says why without the file name."""

    def __init__(self, source: str, topic: str, reason: str) -> None:
        super().__init__(f"{source} [{topic}]: {reason}")
        self.reason = reason


Payloads = Rows | NDArray[np.uint8] | list[bytes]
"""A topic's payloads: rows of one buffer, an ``(n, size)`` matrix, or a list."""


Groups = list[tuple[NDArray[np.int64], NDArray[np.uint8]]]
"""Messages of one stream by payload size: (message indices, ``(n, size)`` payload bytes)."""


def encode_groups(
    store: Typestore, stream: Stream, *, ros1: bool = False
) -> tuple[NDArray[np.int64], Groups]:
    """Serialise a stream: log time of each message [ns] and its payloads, grouped by size.

    A message stream is one group; an analog stream has one group per block size (the
    last block of a recording may be short).
    """
    if isinstance(stream, AnalogStream):
        return _encode_analog(store, stream, ros1=ros1)
    n = len(stream)
    leaves = messages.leaves_from(stream.msgtype, stream.fields)
    strings: dict[str, str | tuple[str, ...]] = {}
    if messages.has_header(store, stream.msgtype):
        leaves.update(messages.stamp_leaves(stream.stamp_ns))
        strings["header.frame_id"] = stream.frame_id
        if ros1:
            leaves["header.seq"] = np.arange(n, dtype=np.uint32)
    matrix = messages.encode_many(store, stream.msgtype, n, leaves, strings=strings, ros1=ros1)
    log = np.asarray(stream.log_time_ns, dtype=np.int64)
    return log, [(np.arange(n, dtype=np.int64), matrix)]


def encode_stream(
    store: Typestore, stream: Stream, *, ros1: bool = False
) -> tuple[NDArray[np.int64], list[bytes]]:
    """Serialise a stream: log times [ns] and one payload per message, in stream order."""
    log, groups = encode_groups(store, stream, ros1=ros1)
    payloads: list[bytes] = [b""] * len(log)
    for idx, matrix in groups:
        for j, i in enumerate(idx.tolist()):
            payloads[i] = matrix[j].tobytes()
    return log, payloads


def _encode_analog(
    store: Typestore, stream: AnalogStream, *, ros1: bool
) -> tuple[NDArray[np.int64], Groups]:
    n = len(stream)
    starts = np.asarray(stream.block_starts, dtype=np.int64)
    stops = np.append(starts[1:], n)
    sizes = stops - starts
    nch = len(stream.channels)
    groups: Groups = []
    for size in np.unique(sizes):
        idx = np.flatnonzero(sizes == size)
        rows = starts[idx][:, None] + np.arange(int(size))[None, :]
        volts = stream.volts[rows].reshape(len(idx), int(size) * nch).astype(np.float32)
        leaves: dict[str, NDArray[Any]] = {
            "volts": volts,
            "sample_period_ns": np.full(len(idx), stream.sample_period_ns, dtype=np.uint64),
            **messages.stamp_leaves(stream.stamp_ns[starts[idx]]),
        }
        if ros1:
            leaves["header.seq"] = idx.astype(np.uint32)
        strings: dict[str, str | tuple[str, ...]] = {
            "header.frame_id": stream.frame_id,
            "channel_names": tuple(stream.channels),
        }
        matrix = messages.encode_many(
            store, schemas.ANALOG_BLOCK, len(idx), leaves, strings=strings, ros1=ros1
        )
        groups.append((idx.astype(np.int64), matrix))
    # A block's log time is the log time of its first sample.
    return np.asarray(stream.log_time_ns[starts], dtype=np.int64), groups


def _batch(store: Typestore, msgtype: str, payloads: Payloads, ros1: bool) -> Batch:
    if isinstance(payloads, Rows):
        try:
            rows = decode_rows(
                store, msgtype, payloads.buf, payloads.starts, payloads.width, ros1=ros1
            )
        except (KeyError, ValueError, IndexError):
            rows = None  # the first message is damaged: let the careful path say which
        if rows is not None:
            return rows
        payloads = payloads.to_list()
    if isinstance(payloads, np.ndarray):
        if payloads.shape[0] == 0:
            return Batch(0)
        batch = decode_uniform(store, msgtype, payloads, ros1=ros1)
        if batch is not None:
            return batch
        payloads = [row.tobytes() for row in payloads]
    return decode_many(store, msgtype, payloads, ros1=ros1)


def decode_stream(
    store: Typestore,
    topic: str,
    msgtype: str,
    log_time_ns: NDArray[np.int64],
    payloads: Payloads,
    *,
    source: str,
    ros1: bool = False,
) -> Stream:
    """Decode one topic's payloads into a stream.

    Raises
    ------
    RecordingError
        Naming ``source`` and ``topic`` when the payloads cannot be decoded.
    """
    try:
        batch = _batch(store, msgtype, payloads, ros1)
    except RecordingError as err:
        raise DecodeError(source, topic, str(err)) from err
    log = np.asarray(log_time_ns, dtype=np.int64)
    if msgtype == schemas.ANALOG_BLOCK:
        return _analog(topic, log, batch, source)
    stamps = messages.stamps_from(batch)
    fields, units = messages.fields_from(msgtype, batch)
    frame = batch.strings.get("header.frame_id", "")
    return MessageStream(
        topic=topic,
        msgtype=msgtype,
        log_time_ns=log,
        stamp_ns=stamps if stamps is not None else log.copy(),
        fields=fields,
        frame_id=frame if isinstance(frame, str) else "",
        units=units,
    )


def decode_topics(
    store: Typestore,
    types: dict[str, str],
    times: dict[str, list[int]],
    payloads: dict[str, list[bytes]],
    *,
    source: str,
    problems: list[ReadProblem],
    ros1: bool = False,
) -> dict[str, Stream]:
    """Decode every topic a bag reader collected (``topic -> msgtype``, log times [ns],
    payloads) into streams; a topic that cannot be decoded, or whose stamps are bad, adds a
    :class:`ReadProblem` to ``problems`` and the others are kept. Topics of types the
    typestore does not know were reported when the typestore was built and are skipped."""
    streams: dict[str, Stream] = {}
    for topic, data in payloads.items():
        msgtype = types[topic]
        if msgtype not in store.fielddefs:
            continue
        try:
            s = decode_stream(
                store,
                topic,
                msgtype,
                np.array(times[topic], dtype=np.int64),
                data,
                source=source,
                ros1=ros1,
            )
        except DecodeError as err:
            problems.append(ReadProblem(source, topic, err.reason))
            continue
        streams[topic] = s
        problems.extend(check_stamps(s, source))
    return streams


def _analog(topic: str, log: NDArray[np.int64], batch: Batch, source: str) -> AnalogStream:
    names = batch.strings.get("channel_names")
    if names is None or isinstance(names, str):
        raise DecodeError(
            source,
            topic,
            "the channel names change from block to block; "
            "split the recording where the DAQ was reconfigured",
        )
    nch = len(names)
    periods = batch.numeric["sample_period_ns"].astype(np.int64)
    if batch.n and not (periods == periods[0]).all():
        raise DecodeError(source, topic, "the DAQ sample period changes mid-recording")
    period = int(periods[0]) if batch.n else 0
    if batch.n and period <= 0:
        raise DecodeError(source, topic, f"the DAQ sample period is {period} ns, not > 0")
    if "volts" in batch.numeric:
        flat = batch.numeric["volts"]
        lengths = np.full(batch.n, flat.shape[1], dtype=np.int64)
    else:
        rows = batch.ragged["volts"]
        lengths = np.array([len(r) for r in rows], dtype=np.int64)
    if batch.n and (nch == 0 or bool((lengths % nch).any())):
        raise DecodeError(
            source, topic, f"a block's volts do not fill whole samples of {nch} channels"
        )
    sizes = lengths // max(nch, 1)
    if batch.n and int(sizes.max()) > (2**62) // period:
        raise DecodeError(
            source, topic, f"a block of {int(sizes.max())} samples at {period} ns overflows time"
        )
    if "volts" in batch.numeric:
        volts = flat.reshape(-1, nch) if nch else np.zeros((0, 0), np.float32)
    else:
        volts = np.concatenate(rows).reshape(-1, nch)
    block_stamp = messages.stamps_from(batch)
    assert block_stamp is not None  # AnalogBlock has a header
    starts = (
        np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        if batch.n
        else (np.zeros(0, np.int64))
    )
    offset = np.arange(volts.shape[0], dtype=np.int64) - np.repeat(starts, sizes)
    frame = batch.strings.get("header.frame_id", "")
    return AnalogStream(
        topic=topic,
        channels=tuple(names),
        sample_period_ns=period,
        stamp_ns=np.repeat(block_stamp, sizes) + offset * period,
        log_time_ns=np.repeat(log, sizes) + offset * period,
        volts=np.ascontiguousarray(volts, dtype=np.float32),
        block_starts=starts,
        frame_id=frame if isinstance(frame, str) else "",
    )


def check_stamps(stream: Stream, source: str) -> list[ReadProblem]:
    """Duplicate and non-monotonic header stamps and log times of a stream, as problems."""
    problems: list[ReadProblem] = []
    for label, t in (("header stamps", stream.stamp_ns), ("log times", stream.log_time_ns)):
        if len(t) < 2:
            continue
        d = np.diff(t)
        back = np.flatnonzero(d < 0)
        dup = np.flatnonzero(d == 0)
        gone_back = f"time goes back by up to {-int(d.min()) * 1e-6:.3f} ms"
        for steps, what in (
            (back, f"non-monotonic {label} ({gone_back})"),
            (dup, f"duplicate {label}"),
        ):
            if steps.size:
                i = int(steps[0]) + 1
                where = f"row {i}, t = {int(t[i])} ns"
                problems.append(ReadProblem(source, stream.topic, f"{steps.size} {what}", where))
    return problems
