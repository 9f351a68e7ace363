"""Fuzz: damaged MCAP files never raise anything but a fieldkit error.

Mutations of a good recording: truncations, byte flips, deleted records and deleted byte
ranges, and flips inside chunks whose CRC has been cleared (so the damage reaches the CDR
decoder instead of being caught by the CRC check). Every read either returns a Recording
(what is readable, with its problems) or raises a FieldkitError; nothing else escapes.
"""

from __future__ import annotations

import struct
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from fieldkit.core.errors import FieldkitError
from fieldkit.recording import Recording, open_recording, write_recording
from fieldkit.recording.mcap import MAGIC
from tests.recording.example import example_recording

N_TRUNCATE, N_FLIP, N_DELETE, N_RANGE, N_NOCRC = 60, 80, 40, 30, 50  # 260 mutations


def _records(data: bytes) -> list[tuple[int, int, int]]:
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data):
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        out.append((data[pos], pos, pos + 9 + length))
        pos += 9 + length
    return out


def _without_chunk_crcs(data: bytes) -> bytes:
    """Zero the uncompressed-CRC field of every chunk (an MCAP may omit chunk CRCs)."""
    out = bytearray(data)
    for op, start, _ in _records(data):
        if op == 0x06:
            out[start + 9 + 24 : start + 9 + 28] = b"\x00\x00\x00\x00"
    return bytes(out)


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    d = tmp_path_factory.mktemp("fuzz")
    rec = example_recording(1.0, seed=11)
    zstd = write_recording(rec, d / "z.mcap", compression="zstd", chunk_size=16384).read_bytes()
    raw = write_recording(rec, d / "n.mcap", compression="none", chunk_size=16384).read_bytes()
    return {"zstd": zstd, "raw": raw, "nocrc": _without_chunk_crcs(raw)}


def _mutations(good: dict[str, bytes]) -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(20261214)
    z, nocrc = good["zstd"], good["nocrc"]
    out: list[tuple[str, bytes]] = [
        ("truncate", z[: int(rng.integers(0, len(z)))]) for _ in range(N_TRUNCATE)
    ]
    out.append(("truncate", z[: len(MAGIC) + 5]))  # nothing readable: always an error
    for _ in range(N_FLIP):
        b = bytearray(z)
        for pos in rng.integers(0, len(b), int(rng.integers(1, 9))):
            b[pos] ^= int(rng.integers(1, 256))
        out.append(("flip", bytes(b)))
    recs = _records(z)
    for k in rng.choice(len(recs), N_DELETE, replace=len(recs) < N_DELETE):
        _, a, e = recs[int(k)]
        out.append(("delete record", z[:a] + z[e:]))
    for _ in range(N_RANGE):
        a = int(rng.integers(8, len(z) - 1))
        out.append(("delete range", z[:a] + z[a + int(rng.integers(1, 2000)) :]))
    chunks = [(a, e) for op, a, e in _records(nocrc) if op == 0x06]
    for _ in range(N_NOCRC):
        a, e = chunks[int(rng.integers(0, len(chunks)))]
        b = bytearray(nocrc)
        for pos in rng.integers(a + 60, e, int(rng.integers(1, 5))):
            b[pos] ^= int(rng.integers(1, 256))
        out.append(("flip, no CRC", bytes(b)))
    return out


def test_no_uncaught_exception(tmp_path: Path, good: dict[str, bytes]) -> None:
    outcomes: Counter[str] = Counter()
    muts = _mutations(good)
    assert len(muts) >= 200
    for i, (kind, data) in enumerate(muts):
        path = tmp_path / f"m{i}.mcap"
        path.write_bytes(data)
        try:
            rec = open_recording(path)
        except FieldkitError as err:
            message = str(err)
            outcomes["error"] += 1
            if str(path) not in message:
                pytest.fail(f"mutation {i} ({kind}): the error does not name the file: {message}")
            continue
        except Exception as err:  # the property under test: nothing else escapes
            pytest.fail(f"mutation {i} ({kind}) raised {type(err).__name__}: {err}")
        assert isinstance(rec, Recording)
        outcomes["damaged" if rec.problems or rec.truncated_at else "clean"] += 1
        path.unlink()
    # the mutations exercise both outcomes, not only one
    assert outcomes["error"] > 0
    assert outcomes["damaged"] > 0
