"""Batch ingest: bad files never stop it, re-runs skip, pool = serial, kill -9 safe."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.ingest.batch import find_recordings, ingest_directory
from fieldkit.recording.mcap import write_mcap
from fieldkit.store import RunStore
from tests.ingest.ingest_helpers import make_recording


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("campaign")
    for i in range(3):
        write_mcap(make_recording(3.0, run_index=i), d / f"run{i}.mcap")
    (d / "empty.mcap").write_bytes(b"")
    (d / "notes.mcap").write_text("this is not an MCAP file\n")
    good = (d / "run0.mcap").read_bytes()
    write_mcap(make_recording(3.0, run_index=7), d / "cut.mcap")
    cut = (d / "cut.mcap").read_bytes()
    (d / "cut.mcap").write_bytes(cut[: len(cut) * 2 // 3])  # cut inside the chunks
    rec = make_recording(3.0, run_index=9)
    del rec.streams["/imu"]
    write_mcap(rec, d / "noimu.mcap")
    (d / "campaign.toml").write_text("# not a recording\n")
    (d / ".hidden.mcap").write_bytes(good)
    return d


def test_find_recordings_skips_other_and_hidden_files(campaign: Path) -> None:
    names = [p.name for p in find_recordings(campaign)]
    assert names == [
        "cut.mcap",
        "empty.mcap",
        "noimu.mcap",
        "notes.mcap",
        "run0.mcap",
        "run1.mcap",
        "run2.mcap",
    ]


def test_batch_continues_past_bad_files_and_rerun_skips(
    campaign: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    store = RunStore(tmp_path / "store")
    with caplog.at_level(logging.INFO, logger="fieldkit.ingest"):
        report = ingest_directory(campaign, store, workers=1, progress=False)
    by_name = {Path(r.source).name: r for r in report.reports}
    assert (report.n_ok, report.n_skipped, report.n_failed) == (4, 0, 3)
    assert "the file is empty" in by_name["empty.mcap"].error
    assert "not a recording fieldkit reads" in by_name["notes.mcap"].error
    assert "'/imu' is missing" in by_name["noimu.mcap"].error
    for name in ("empty.mcap", "notes.mcap", "noimu.mcap"):
        assert str(campaign / name) in by_name[name].error  # the message names the file
    cut = by_name["cut.mcap"]
    assert cut.status == "ok"
    assert not cut.usable  # truncated: the readable part is kept, flagged
    [flag] = [f for f in cut.flags if f.code == "truncated"]
    assert "at byte" in flag.message
    assert len(store.failures()) == 3
    assert [m.run_index for m in store.runs()] == [0, 1, 2, 7]
    assert [m.run_index for m in store.runs(usable_only=True)] == [0, 1, 2]
    assert sum("ingest [" in r.getMessage() for r in caplog.records) == 7  # plain log lines
    again = ingest_directory(campaign, store, workers=1, progress=False)
    assert (again.n_ok, again.n_skipped, again.n_failed) == (0, 4, 3)
    assert store.verify().complete
    assert "4 skipped, 3 failed" in str(again)
    assert list(again.to_pandas()["status"]).count("skipped") == 4


@pytest.mark.slow
def test_process_pool_gives_the_serial_result(campaign: Path, tmp_path: Path) -> None:
    serial, pooled = RunStore(tmp_path / "a"), RunStore(tmp_path / "b")
    ingest_directory(campaign, serial, workers=1, progress=False)
    report = ingest_directory(campaign, pooled, workers=2, progress=False)
    assert report.workers == 2
    assert (report.n_ok, report.n_failed) == (4, 3)
    assert [m.run_id for m in serial.runs()] == [m.run_id for m in pooled.runs()]
    for meta in serial.runs():
        pd.testing.assert_frame_equal(serial.get(meta.run_id).data, pooled.get(meta.run_id).data)


_INGEST = textwrap.dedent(
    """
    import sys
    from fieldkit.ingest.batch import ingest_directory
    from fieldkit.store import RunStore
    print("start", flush=True)
    ingest_directory({src!r}, RunStore({root!r}), workers=1, progress=False)
    print("done", flush=True)
    """
)


@pytest.mark.slow
def test_ingest_killed_at_random_points_leaves_a_consistent_store(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    for i in range(6):
        write_mcap(make_recording(4.0, run_index=i), src / f"run{i}.mcap")
    root = tmp_path / "store"
    script = _INGEST.format(src=str(src), root=str(root))
    rng = np.random.default_rng(7)
    for _ in range(4):
        proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "start"
        time.sleep(float(rng.uniform(0.0, 1.5)))
        os.kill(proc.pid, 9)
        proc.wait()
        store = RunStore(root)
        check = store.verify()
        assert check.consistent, str(check)  # no row without its file, no partial file
        for meta in store.runs():
            store.get(meta.run_id)
    store = RunStore(root)
    store.remove_stale_temps()
    report = ingest_directory(src, store, workers=1, progress=False)
    assert report.n_failed == 0
    assert report.n_ok + report.n_skipped == 6
    assert store.verify().complete, str(store.verify())
    assert len(store.runs()) == 6


def test_the_catalog_file_alone_holds_the_runs_while_workers_stay_open(
    tmp_path: Path, sample_recordings: list[Path]
) -> None:
    """A shared executor's workers keep their catalog connections open after the stage (the
    demo runs ingest, studies, checks and report on one pool): the database file, without
    its write-ahead log, must already hold every run, as a report's provenance hashes it."""
    import shutil
    import sqlite3

    from fieldkit.core.executor import ProcessExecutor
    from fieldkit.ingest.batch import ingest_on

    store = RunStore(tmp_path / "store")
    with ProcessExecutor(2) as ex:
        report = ingest_on(ex, sample_recordings, store)
        copy = tmp_path / "copy.sqlite"
        shutil.copyfile(store.root / "catalog.sqlite", copy)
        con = sqlite3.connect(copy)
        try:
            n_runs = con.execute("SELECT count(*) FROM runs").fetchone()[0]
        finally:
            con.close()
    assert report.n_ok > 0
    assert n_runs == report.n_ok
