"""200+ mutations of a good recording: every one ends as a stored run or a recorded
failure, none as an exception from a lower layer, and the store stays consistent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fieldkit.ingest.batch import ingest_directory
from fieldkit.recording.mcap import write_mcap
from fieldkit.store import RunStore
from tests.ingest.ingest_helpers import make_recording

N_TRUNCATE, N_FLIP, N_DELETE = 80, 80, 50


def mutations(good: bytes, seed: int) -> list[tuple[str, bytes]]:
    rng = np.random.default_rng(seed)
    out: list[tuple[str, bytes]] = []
    for i in range(N_TRUNCATE):
        cut = int(rng.integers(0, len(good)))
        out.append((f"trunc{i:03d}", good[:cut]))
    for i in range(N_FLIP):
        b = bytearray(good)
        for pos in rng.integers(0, len(good), int(rng.integers(1, 5))):
            b[pos] ^= 1 << int(rng.integers(0, 8))
        out.append((f"flip{i:03d}", bytes(b)))
    for i in range(N_DELETE):
        start = int(rng.integers(0, len(good)))
        stop = min(len(good), start + int(rng.integers(1, 600)))
        out.append((f"del{i:03d}", good[:start] + good[stop:]))
    return out


@pytest.mark.slow
def test_mutated_recordings_never_escape_or_corrupt_the_store(tmp_path: Path) -> None:
    good_path = tmp_path / "good.mcap"
    write_mcap(make_recording(2.5), good_path, chunk_size=16_384)  # several chunks
    good = good_path.read_bytes()
    assert good.count(b"test/passive/00") == 1  # the run id, in the metadata record
    src = tmp_path / "mutants"
    src.mkdir()
    cases = mutations(good, seed=11)
    assert len(cases) >= 200
    for i, (name, data) in enumerate(cases):
        # each mutant claims its own run id so that they do not replace one another
        own_id = f"m{i:03d}/passive/00".encode()  # same length as the original id
        (src / f"{name}.mcap").write_bytes(data.replace(b"test/passive/00", own_id))
    store = RunStore(tmp_path / "store")
    report = ingest_directory(src, store, workers=1, progress=False)
    assert len(report.reports) == len(cases)
    # every failure is a fieldkit error naming the file, never a wrapped lower-layer crash
    unexpected = [r.error for r in report.failed if "unexpected" in r.error]
    assert unexpected == []
    assert all(r.source in r.error for r in report.failed)
    assert report.n_ok + report.n_failed == len(cases)
    assert report.n_ok > 0  # the mutations do both
    assert report.n_failed > 0
    assert len(store.runs()) == report.n_ok  # one run per readable mutant, none lost
    check = store.verify()
    assert check.complete, str(check)
    for meta in store.runs():
        run = store.get(meta.run_id)
        assert np.isfinite(run.data["t"]).all()
    assert len(store.failures()) == report.n_failed
