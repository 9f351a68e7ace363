"""A bound on how many bytes one recording may decompress to, and bounded decompressors.

Chunked formats (MCAP, ROS 1 bags, ROS 2 bags with mcap storage) declare each chunk's
uncompressed size. A reader claims that size from the file's :class:`Budget` before it
decompresses the chunk, and decompresses with an output bound, so that a file whose
declared sizes add up to more than the limit, or a chunk that expands beyond its declared
size (a decompression bomb or a damaged file), is refused with a :class:`RecordingError`
before the memory is taken.

The default limit (:func:`default_limit`) is :data:`RATIO` times the file's size on disk,
and never less than :data:`FLOOR_BYTES`: sensor data (noisy floating-point samples)
compresses to a few times smaller at most, so a genuine run stays far below the ratio,
while a bomb's runs of repeated bytes compress a thousand times and more. The floor keeps
short recordings, whose fixed overheads compress well, from ever meeting the bound.
"""

from __future__ import annotations

import bz2
from collections.abc import Callable
from dataclasses import dataclass

from fieldkit.core.errors import RecordingError

FLOOR_BYTES = 256 << 20
"""Smallest default limit on a file's total decompressed size [bytes] (256 MiB)."""
RATIO = 64
"""Default limit on a file's total decompressed size, as a multiple of its size on disk."""
OPTION = "fieldkit ingest --max-decompressed BYTES (open_recording(..., max_decompressed=BYTES))"
"""How a user raises the limit, named in every refusal."""


def default_limit(file_bytes: int) -> int:
    """The default limit on the total decompressed size of a file of ``file_bytes`` [bytes]."""
    return max(FLOOR_BYTES, RATIO * max(file_bytes, 0))


class DecompressionLimitError(RecordingError):
    """A recording would decompress to more than its limit allows."""


@dataclass
class Budget:
    """The decompressed bytes one file may still claim.

    Parameters
    ----------
    source
        The file, named in the refusal.
    limit
        Total decompressed size allowed [bytes].
    """

    source: str
    limit: int
    used: int = 0
    """Bytes claimed so far [bytes]."""

    @classmethod
    def for_file(cls, source: str, file_bytes: int, max_decompressed: int | None) -> Budget:
        """A budget of ``max_decompressed`` bytes, or :func:`default_limit` when None.

        Raises
        ------
        RecordingError
            If ``max_decompressed`` is negative.
        """
        if max_decompressed is not None and max_decompressed < 0:
            raise RecordingError(
                f"{source}: max_decompressed must be >= 0 bytes, got {max_decompressed}"
            )
        limit = default_limit(file_bytes) if max_decompressed is None else int(max_decompressed)
        return cls(source, limit)

    def claim(self, nbytes: int, where: str) -> None:
        """Claim ``nbytes`` [bytes] for the chunk at ``where`` before decompressing it.

        Raises
        ------
        DecompressionLimitError
            If the claim would take the file past its limit.
        """
        if nbytes < 0 or nbytes > self.limit - self.used:
            raise DecompressionLimitError(
                f"{self.source}: {where} declares {nbytes} bytes uncompressed, which takes the "
                f"file past its limit of {self.limit} bytes decompressed in total "
                f"({self.used} claimed before it): a damaged file or a decompression bomb; "
                f"if the recording is genuine, raise the limit with {OPTION}"
            )
        self.used += nbytes


class OversizeError(RecordingError):
    """A chunk decompresses to more bytes than its bound."""


def _zstd(data: bytes | memoryview, bound: int) -> bytes:
    import zstandard  # a dependency of mcap; imported where needed

    reader = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
    parts: list[bytes] = []
    n = 0
    while n <= bound:
        part = reader.read(bound + 1 - n)
        if not part:
            break
        parts.append(part)
        n += len(part)
    return b"".join(parts)


def _lz4(data: bytes | memoryview, bound: int) -> bytes:
    import lz4.frame  # type: ignore[import-untyped]

    parts: list[bytes] = []
    n = 0
    rest: bytes | memoryview = data
    while n <= bound and len(rest):
        dec = lz4.frame.LZ4FrameDecompressor()
        part = dec.decompress(rest, max_length=bound + 1 - n)
        parts.append(part)
        n += len(part)
        if not dec.eof:
            if dec.needs_input:
                break  # a cut frame: the complete blocks are kept
            continue  # the bound is reached: n > bound ends the loop
        rest = dec.unused_data or b""
    return b"".join(parts)


def _bz2(data: bytes | memoryview, bound: int) -> bytes:
    parts: list[bytes] = []
    n = 0
    rest = bytes(data)
    while n <= bound and rest:
        dec = bz2.BZ2Decompressor()
        part = dec.decompress(rest, max_length=bound + 1 - n)
        parts.append(part)
        n += len(part)
        while not dec.eof and not dec.needs_input and n <= bound:
            part = dec.decompress(b"", max_length=bound + 1 - n)
            parts.append(part)
            n += len(part)
        if not dec.eof:
            break
        rest = dec.unused_data
    return b"".join(parts)


DECOMPRESSORS: dict[str, Callable[[bytes | memoryview, int], bytes]] = {
    "zstd": _zstd,
    "lz4": _lz4,
    "bz2": _bz2,
}
"""Bounded decompressors by compression name: ``(data, bound)`` -> at most ``bound + 1``
bytes, so that one byte more than the bound shows the data expands beyond it."""


def decompress(data: bytes | memoryview, compression: str, bound: int, where: str) -> bytes:
    """Decompress ``data`` to at most ``bound`` bytes (concatenated frames/streams included).

    Raises
    ------
    OversizeError
        If the data expands beyond ``bound`` [bytes] (a damaged size field or a bomb).
    RecordingError
        If the compression is unknown.
    """
    if compression in ("", "none"):
        out = bytes(data)
    elif compression in DECOMPRESSORS:
        out = DECOMPRESSORS[compression](data, bound)
    else:
        raise RecordingError(f"{where}: unsupported chunk compression {compression!r}")
    if len(out) > bound:
        raise OversizeError(
            f"{where} decompresses to more than the {bound} bytes it declares "
            "(a damaged size field or a decompression bomb)"
        )
    return out
