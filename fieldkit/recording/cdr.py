"""Vectorised decoding of many serialised ROS messages of one type at once.

Messages on one topic almost always share one byte layout, so the layout is planned once,
from the first message (:func:`plan`), and every numeric field of every message is read in
one numpy operation on an ``(n_messages, size)`` byte matrix. The plan is checked, not
trusted: batches whose length prefixes, strings or sizes differ are split and planned
again, and what still differs is decoded message by message with rosbags. ROS 2 CDR and
ROS 1 serialisation are both handled. Design: ``docs/recording.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from fieldkit.core.errors import RecordingError

_SIZES: dict[str, tuple[int, str]] = {
    "bool": (1, "u1"),
    "byte": (1, "u1"),
    "char": (1, "u1"),
    "int8": (1, "i1"),
    "uint8": (1, "u1"),
    "int16": (2, "<i2"),
    "uint16": (2, "<u2"),
    "int32": (4, "<i4"),
    "uint32": (4, "<u4"),
    "int64": (8, "<i8"),
    "uint64": (8, "<u8"),
    "float32": (4, "<f4"),
    "float64": (8, "<f8"),
}

Strings = str | tuple[str, ...]

_WIDE = 256
"""Fields of at least this many bytes are gathered directly [bytes]."""


@dataclass(frozen=True)
class NumericField:
    """One numeric field (scalar, fixed array or sequence) at a fixed byte offset."""

    name: str
    """Dotted path, e.g. ``header.stamp.sec`` or ``orientation.w``."""
    dtype: str
    """numpy dtype string (little-endian)."""
    offset: int
    """Byte offset of the first element from the start of the payload."""
    count: int
    """Number of elements (1 for a scalar)."""
    is_array: bool
    """True for fixed arrays and sequences (decoded as ``(n, count)``)."""


@dataclass(frozen=True)
class Layout:
    """The byte layout of one serialised message, planned from a sample message."""

    size: int
    """Payload size [bytes] the plan accounts for."""
    numeric: tuple[NumericField, ...]
    strings: dict[str, Strings]
    """String fields (and string sequences) as read from the sample message."""
    invariant: tuple[tuple[int, int], ...]
    """Byte ranges ``[start, stop)`` (lengths, strings) that fix the layout."""


@dataclass
class Batch:
    """Decoded fields of ``n`` messages of one type.

    ``numeric`` maps a dotted field path to an array of shape ``(n,)`` (scalars) or
    ``(n, count)`` (arrays and sequences of equal length); sequences whose length varies
    from message to message are in ``ragged`` as one array per message. ``strings`` holds
    string fields: one value when all messages agree, else one per message in ``ragged_strings``.
    """

    n: int
    numeric: dict[str, NDArray[Any]] = field(default_factory=dict)
    ragged: dict[str, list[NDArray[Any]]] = field(default_factory=dict)
    strings: dict[str, Strings] = field(default_factory=dict)
    ragged_strings: dict[str, list[Strings]] = field(default_factory=dict)


class _Planner:
    def __init__(self, store: Typestore, data: bytes | memoryview, ros1: bool) -> None:
        self.store = store
        self.data = bytes(data)
        self.ros1 = ros1
        self.origin = 0 if ros1 else 4
        self.pos = self.origin
        self.numeric: list[NumericField] = []
        self.strings: dict[str, Strings] = {}
        self.invariant: list[tuple[int, int]] = []

    def _align(self, size: int) -> None:
        if not self.ros1 and size > 1:
            rel = self.pos - self.origin
            self.pos += (-rel) % size

    def _u32(self) -> int:
        self._align(4)
        if self.pos + 4 > len(self.data):
            raise ValueError("payload too short for a length prefix")
        value = int.from_bytes(self.data[self.pos : self.pos + 4], "little")
        self.invariant.append((self.pos, self.pos + 4))
        self.pos += 4
        return value

    def _string(self) -> str:
        n = self._u32()
        stop = self.pos + n
        if stop > len(self.data):
            raise ValueError("string runs past the payload")
        raw = self.data[self.pos : stop]
        self.invariant.append((self.pos, stop))
        self.pos = stop
        if not self.ros1:
            raw = raw[:-1] if raw.endswith(b"\x00") else raw
        return raw.decode("utf-8", errors="replace")

    def _numeric(self, name: str, typename: str, count: int, is_array: bool) -> None:
        size, dtype = _SIZES[typename]
        if count:
            self._align(size)
        self.numeric.append(NumericField(name, dtype, self.pos, count, is_array))
        self.pos += size * count

    def _elements(self, name: str, sub: tuple[Any, Any], count: int, is_array: bool) -> None:
        kind, spec = sub
        # every element takes at least one byte: a count beyond the bytes left is damage
        # (and would otherwise plan billions of elements)
        if count > len(self.data) - self.pos:
            raise ValueError(
                f"{name}: {count} elements declared, {len(self.data) - self.pos} bytes left"
            )
        if kind == Nodetype.BASE and spec[0] in ("string", "wstring"):
            self.strings[name] = tuple(self._string() for _ in range(count))
        elif kind == Nodetype.BASE:
            self._numeric(name, spec[0], count, is_array)
        else:
            for i in range(count):
                self.message(spec, f"{name}[{i}].")

    def message(self, msgtype: str, prefix: str = "") -> None:
        if msgtype not in self.store.fielddefs:
            raise KeyError(msgtype)
        _, fields = self.store.fielddefs[msgtype]
        for fname, desc in fields:
            kind, spec = cast("tuple[Any, Any]", desc)
            name = prefix + fname
            if kind == Nodetype.BASE:
                if spec[0] in ("string", "wstring"):
                    self.strings[name] = self._string()
                else:
                    self._numeric(name, spec[0], 1, False)
            elif kind == Nodetype.NAME:
                self.message(spec, name + ".")
            elif kind == Nodetype.ARRAY:
                sub, length = spec
                self._elements(name, sub, length, True)
            elif kind == Nodetype.SEQUENCE:
                sub, _bound = spec
                self._elements(name, sub, self._u32(), True)
            else:  # pragma: no cover - rosbags has no other node types
                raise ValueError(f"unsupported node type {kind}")


def plan(store: Typestore, msgtype: str, data: bytes | memoryview, *, ros1: bool = False) -> Layout:
    """Plan the layout of ``msgtype`` from one serialised message.

    Raises
    ------
    KeyError
        If the type (or a nested type) is not in ``store``.
    ValueError
        If ``data`` is too short for the type.
    """
    p = _Planner(store, data, ros1)
    p.message(msgtype)
    return Layout(p.pos, tuple(p.numeric), dict(p.strings), tuple(p.invariant))


def _rows(buf: NDArray[np.uint8], starts: NDArray[np.int64], width: int) -> NDArray[np.uint8]:
    """``width`` bytes at each offset of ``starts``, as an ``(n, width)`` matrix (one copy).

    A sliding-window view of the buffer indexed by the starts: numpy copies whole rows, which
    is several times faster than a compiled byte loop.
    """
    if width == 0:
        return np.zeros((len(starts), 0), dtype=np.uint8)
    return np.lib.stride_tricks.sliding_window_view(buf, width)[starts]


def _merged(ranges: tuple[tuple[int, int], ...]) -> list[tuple[int, int]]:
    """Invariant ranges with gaps of less than 4 bytes (CDR padding) closed."""
    out: list[tuple[int, int]] = []
    for a, b in ranges:
        if b <= a:
            continue
        if out and a - out[-1][1] < 4:
            out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def decode_rows(
    store: Typestore,
    msgtype: str,
    buf: NDArray[np.uint8],
    starts: NDArray[np.int64],
    width: int,
    *,
    ros1: bool = False,
) -> Batch | None:
    """Decode ``n`` same-size messages lying at ``starts`` in ``buf``, or None if their
    layouts differ (then :func:`decode_many` handles them).

    Parameters
    ----------
    buf
        One-dimensional byte buffer (e.g. a decompressed MCAP chunk).
    starts
        Offset of each message's payload in ``buf`` [bytes].
    width
        Payload size [bytes], the same for all.
    """
    n = len(starts)
    if n == 0:
        return Batch(0)
    s0 = int(starts[0])
    layout = plan(store, msgtype, buf[s0 : s0 + width].tobytes(), ros1=ros1)
    if layout.size != width:
        return None
    # Wide fields (sample blocks) are gathered on their own. Everything else (stamps,
    # vectors, covariances, and the length prefixes and strings that fix the layout) comes
    # from one gather of the span it covers: one copy, then column views.
    wide = [f for f in layout.numeric if np.dtype(f.dtype).itemsize * f.count >= _WIDE]
    narrow = [f for f in layout.numeric if np.dtype(f.dtype).itemsize * f.count < _WIDE]
    checks = _merged(layout.invariant)
    ends = [(f.offset, f.offset + np.dtype(f.dtype).itemsize * f.count) for f in narrow] + checks
    numeric: dict[str, NDArray[Any]] = {}
    if ends:
        lo = min(a for a, _ in ends)
        hi = max(b for _, b in ends)
        span = _rows(buf, starts + lo, hi - lo)
        first = buf[s0 + lo : s0 + hi]
        for a, b in checks:
            if not bool((span[:, a - lo : b - lo] == first[a - lo : b - lo]).all()):
                return None
        for f in narrow:
            dt = np.dtype(f.dtype)
            c = f.offset - lo
            # A strided view into ``span`` (last axis contiguous), no copy.
            values = span[:, c : c + dt.itemsize * f.count].view(dt)
            numeric[f.name] = values if f.is_array else values[:, 0]
    for f in wide:
        dt = np.dtype(f.dtype)
        values = _rows(buf, starts + f.offset, dt.itemsize * f.count).view(dt).reshape(n, f.count)
        numeric[f.name] = values
    return Batch(n, numeric, strings=dict(layout.strings))


def decode_uniform(
    store: Typestore, msgtype: str, payload: NDArray[np.uint8], *, ros1: bool = False
) -> Batch | None:
    """Decode an ``(n, size)`` byte matrix of same-layout messages, or None if they differ."""
    n, width = payload.shape
    flat = np.ascontiguousarray(payload).reshape(-1)
    return decode_rows(store, msgtype, flat, np.arange(n, dtype=np.int64) * width, width, ros1=ros1)


def _stack(parts: list[Batch], order: NDArray[np.int64], n: int) -> Batch:
    """Merge batches decoded from groups of messages back into message order."""
    out = Batch(n)
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.arange(n)
    keys = list(dict.fromkeys(k for p in parts for k in (*p.numeric, *p.ragged)))
    for key in keys:
        arrays = [p.numeric.get(key) for p in parts]
        if (
            all(a is not None for a in arrays)
            and len({a.shape[1:] for a in arrays if a is not None}) == 1
        ):
            merged = np.concatenate([a for a in arrays if a is not None])
            out.numeric[key] = merged[inverse]
        else:
            rows: list[NDArray[Any]] = []
            for p in parts:
                a = p.numeric.get(key)
                rows.extend(a if a is not None else p.ragged[key])
            out.ragged[key] = [rows[i] for i in inverse]
    for key in parts[0].strings:
        values: list[Strings] = []
        for p in parts:
            values.extend([p.strings[key]] * p.n if key in p.strings else p.ragged_strings[key])
        ordered = [values[i] for i in inverse]
        if all(v == ordered[0] for v in ordered):
            out.strings[key] = ordered[0]
        else:
            out.ragged_strings[key] = ordered
    return out


def decode_many(
    store: Typestore,
    msgtype: str,
    payloads: Sequence[bytes | memoryview],
    *,
    ros1: bool = False,
) -> Batch:
    """Decode a list of serialised messages of one type, fast when they share a layout.

    Raises
    ------
    RecordingError
        If the type is unknown or a message cannot be decoded.
    """
    n = len(payloads)
    if n == 0:
        return Batch(0)
    lengths = np.fromiter((len(p) for p in payloads), dtype=np.int64, count=n)
    try:
        if (lengths == lengths[0]).all():
            matrix = np.frombuffer(b"".join(payloads), dtype=np.uint8).reshape(n, int(lengths[0]))
            batch = decode_uniform(store, msgtype, matrix, ros1=ros1)
            if batch is not None:
                return batch
        return _decode_grouped(store, msgtype, payloads, lengths, ros1=ros1)
    except KeyError as err:
        raise RecordingError(
            f"unknown schema: {msgtype!r} needs the type {err.args[0]!r}, which no schema "
            "in the file or in fieldkit defines"
        ) from err
    except (ValueError, IndexError) as err:
        raise RecordingError(f"a {msgtype} message cannot be decoded: {err}") from err


def _decode_grouped(
    store: Typestore,
    msgtype: str,
    payloads: Sequence[bytes | memoryview],
    lengths: NDArray[np.int64],
    *,
    ros1: bool,
) -> Batch:
    parts: list[Batch] = []
    order_parts: list[NDArray[np.int64]] = []
    for length in np.unique(lengths):
        idx = np.flatnonzero(lengths == length)
        matrix = np.frombuffer(b"".join(payloads[int(i)] for i in idx), dtype=np.uint8)
        matrix = matrix.reshape(len(idx), int(length))
        batch = decode_uniform(store, msgtype, matrix, ros1=ros1) if len(idx) > 1 else None
        if batch is not None:
            parts.append(batch)
            order_parts.append(idx)
            continue
        for i in idx:  # layouts differ message to message: plan each one
            row = np.frombuffer(bytes(payloads[int(i)]), dtype=np.uint8).reshape(1, -1)
            single = decode_uniform(store, msgtype, row, ros1=ros1)
            if single is None:
                raise ValueError(f"message {i} is {int(length)} bytes, not what its type needs")
            parts.append(_as_ragged(single))
            order_parts.append(np.array([i], dtype=np.int64))
    return _stack(parts, np.concatenate(order_parts), len(payloads))


def _as_ragged(batch: Batch) -> Batch:
    """A one-message batch whose arrays may not stack with others: keep arrays as rows."""
    out = Batch(1, strings=batch.strings)
    for key, value in batch.numeric.items():
        if value.ndim == 2:
            out.ragged[key] = [value[0]]
        else:
            out.numeric[key] = value
    return out
