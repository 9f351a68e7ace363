"""The run store: round trip, layout readable by Hive readers, catalog, consistency."""

from __future__ import annotations

import json
import os
import subprocess
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.dataset as ds
import pyarrow.parquet as pq
import pytest

from fieldkit import __version__
from fieldkit.core.atomic import STALE_AGE_S, TEMP_MARK
from fieldkit.core.errors import StoreError
from fieldkit.core.run import QualityFlag, Run, RunMeta
from fieldkit.store import RunStore, run_from_arrow, run_to_arrow
from tests.store.store_helpers import make_run, python_child


def test_put_get_round_trip_is_exact(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    flag = QualityFlag("dropout", "/imu", "gap of 0.2 s at t=3.1 s", "warning")
    run = make_run(3, quality=[flag])
    row = store.put(run)
    back = store.get(run.meta.run_id)
    pd.testing.assert_frame_equal(back.data, run.data)  # float64 stored losslessly
    assert back.meta == run.meta
    assert back.units == run.units
    assert back.quality == [flag]
    assert row.data_path == (
        "runs/campaign=demo/controller=passive/run=demo%2Fpassive%2F03/part-0.parquet"
    )
    assert row.fieldkit_version == __version__
    assert row.n_samples == len(run.data)
    problems = store.catalog.problems(run.meta.run_id)
    assert [(p.code, p.channel) for p in problems] == [("dropout", "/imu")]


def test_parquet_carries_units_and_metadata(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    run = make_run(1)
    store.put(run)
    schema = pq.read_schema(store.path_for(run.meta))
    assert schema.field("body_acc").metadata == {b"unit": b"m/s^2"}
    assert schema.field("t").metadata == {b"unit": b"s"}
    meta = json.loads(schema.metadata[b"fieldkit.meta"])
    assert meta["run_id"] == "demo/passive/01"
    assert schema.metadata[b"fieldkit.version"] == __version__.encode()
    # the file alone is enough to rebuild the run
    assert run_from_arrow(pq.read_table(store.path_for(run.meta)), "x").meta == run.meta
    assert run_to_arrow(run).num_rows == len(run.data)


def test_hive_layout_reads_as_one_dataset(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    for ctrl in ("passive", "afsa-bp-ts"):
        for i in range(3):
            store.put(make_run(i, controller=ctrl))
    # a stray temporary file, as a killed writer leaves, must be invisible to readers
    stray = store.path_for(make_run(0).meta).with_name(f"{TEMP_MARK}dead-part-0.parquet")
    stray.write_bytes(b"PAR1 half written")
    hour_ago = time.time() - 2 * STALE_AGE_S  # no writer in its name: stale by its age
    os.utime(stray, (hour_ago, hour_ago))
    table = ds.dataset(store.runs_dir, format="parquet", partitioning="hive").to_table()
    df = table.to_pandas()
    assert len(df) == 6 * 400
    assert set(df["controller"]) == {"passive", "afsa-bp-ts"}
    assert set(df["run"]) == {
        f"demo/{c}/{i:02d}" for c in ("passive", "afsa-bp-ts") for i in range(3)
    }
    assert store.dataset().to_table().num_rows == 6 * 400  # the same through the store
    # pandas over the root (pyarrow engine) reads it too
    assert len(pd.read_parquet(store.runs_dir)) == 6 * 400
    check = store.verify()
    assert check.consistent
    assert check.temps == [stray.relative_to(store.root).as_posix()]
    assert store.remove_stale_temps() == [stray]
    assert store.verify().complete


def test_runs_filters_and_usable_only(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    bad = QualityFlag("truncated", "", "file ends at t=20 s", "error")
    store.put(make_run(0))
    store.put(make_run(1, quality=[bad]))
    store.put(make_run(0, controller="bp-ts"))
    assert [m.run_id for m in store.runs()] == [
        "demo/bp-ts/00",
        "demo/passive/00",
        "demo/passive/01",
    ]
    assert [m.run_id for m in store.runs(controller="passive", usable_only=True)] == [
        "demo/passive/00"
    ]
    assert store.runs(campaign="other") == []
    assert store.runs(controller="passive")[1] == make_run(1).meta


def test_put_replaces_and_is_idempotent(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    run = make_run(0)
    store.put(run)
    store.put(run)
    assert len(store.catalog.rows()) == 1
    assert store.current(run.meta.source_sha256) is not None
    assert store.current("f" * 64) is None
    newer = make_run(0, seed=5, sha="e" * 64)
    store.put(newer)  # same run id, same source file, new bytes: replaced
    pd.testing.assert_frame_equal(store.get("demo/passive/00").data, newer.data)
    assert store.current(run.meta.source_sha256) is None


def test_same_run_id_from_other_existing_file_is_refused(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    a.write_bytes(b"a")
    b.write_bytes(b"b")
    first = make_run(0)
    store.put(Run(meta=_with(first.meta, source_file=str(a)), data=first.data))
    second = Run(
        meta=_with(first.meta, source_file=str(b), source_sha256="b" * 64), data=first.data
    )
    with pytest.raises(StoreError, match=r"run id 'demo/passive/00' from .*b\.mcap is already"):
        store.put(second)


def _with(meta: RunMeta, **changes: object) -> RunMeta:
    data = meta.to_dict()
    data.update(changes)
    return RunMeta.from_dict(data)


def test_failure_rows_and_supersession(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    src = "/nowhere/demo-passive-0.mcap"
    store.record_failure(src, "bad CRC in chunk 3 (topic /imu)", channel="/imu")
    [failed] = store.failures()
    assert failed.status == "failed"
    assert failed.source_file == src
    assert "bad CRC" in failed.error
    assert (failed.channel, failed.code) == ("/imu", "ingest_failed")
    assert store.catalog.problems() == []  # failures have their own table
    with pytest.raises(StoreError, match="is not in the store"):
        store.get(f"failed:{src}")
    assert store.runs() == []
    store.put(make_run(0))  # the file was fixed and re-ingested: failure superseded
    assert store.failures() == []


def test_get_unknown_lists_held_runs(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    store.put(make_run(0))
    with pytest.raises(StoreError, match=r"'nope' is not in the store; runs held: demo/passive/00"):
        store.get("nope")


def test_verify_detects_missing_mismatched_and_partial(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    for i in range(3):
        store.put(make_run(i))
    p0 = store.path_for(make_run(0).meta)
    p1 = store.path_for(make_run(1).meta)
    p2 = store.path_for(make_run(2).meta)
    p0.unlink()
    pq.write_table(run_to_arrow(make_run(1, sha="9" * 64)), p1)  # foreign bytes
    p2.write_bytes(p2.read_bytes()[:100])  # a partial file made visible
    check = store.verify()
    assert check.missing == ["demo/passive/00"]
    assert check.mismatched == ["demo/passive/01"]
    assert len(check.unreadable) == 1
    assert "run=demo%2Fpassive%2F02" in check.unreadable[0]
    assert not check.consistent
    with pytest.raises(StoreError, match="other source bytes"):
        store.get("demo/passive/01")
    with pytest.raises(StoreError, match="cannot read"):
        store.get("demo/passive/02")


def test_catalog_tables_as_pandas(tmp_path: Path) -> None:
    store = RunStore(tmp_path / "s")
    store.put(make_run(0, quality=[QualityFlag("gap", "/imu", "x")]))
    store.record_failure("/x.mcap", "empty file")
    runs = store.catalog.to_pandas("runs")
    assert list(runs["status"]) == ["ok"]
    assert list(store.catalog.to_pandas("problems")["code"]) == ["gap"]
    failures = store.catalog.to_pandas("failures")
    assert list(failures[["source_file", "code", "error"]].itertuples(index=False)) == [
        ("/x.mcap", "ingest_failed", "empty file")
    ]
    with pytest.raises(StoreError, match="no table 'x'"):
        store.catalog.to_pandas("x")


_WRITER = textwrap.dedent(
    """
    from tests.store.store_helpers import make_run
    from fieldkit.store import RunStore
    store = RunStore({root!r})
    i = 0
    while True:
        store.put(make_run(i % 12, n=4000, seed=i, sha=f"{{i:064x}}"))
        print(i, flush=True)
        i += 1
    """
)


def test_kill_minus_nine_during_puts_leaves_store_consistent(tmp_path: Path) -> None:
    """A writer killed (SIGKILL) at random instants never leaves a row without its file,
    a row pointing at other bytes, or a visible partial Parquet file."""
    root = tmp_path / "s"
    script = _WRITER.format(root=str(root))
    rng = np.random.default_rng(42)
    for _ in range(4):
        proc = python_child(script, stdout=subprocess.PIPE)
        assert proc.stdout is not None
        assert proc.stdout.readline(), "writer died before its first put"
        time.sleep(float(rng.uniform(0.0, 0.3)))
        os.kill(proc.pid, 9)
        proc.wait()
        check = RunStore(root).verify()
        assert check.consistent, str(check)
        for meta in RunStore(root).runs():
            RunStore(root).get(meta.run_id)
    # re-running the writes completes the store: no orphan, no temporary file left
    store = RunStore(root)
    store.remove_stale_temps()
    for i in range(12):
        store.put(make_run(i, n=4000, seed=i, sha=f"{i:064x}"))
    assert store.verify().complete, str(store.verify())
    assert len(store.runs()) == 12


def test_rename_happens_under_the_catalog_lock(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Writer A has moved its file into place but not committed; writer B, replacing the
    same run, must wait for A's commit. Were the rename outside the lock, B would finish
    first and A's later commit would leave A's row describing B's file."""
    import threading

    import fieldkit.store.runstore as rs

    root = tmp_path / "s"
    RunStore(root).put(make_run(0, sha="0" * 64))
    a_published, b_done = threading.Event(), threading.Event()
    real_publish = rs.publish
    first = [True]

    def slow_publish(tmp: Path, final: Path) -> None:
        real_publish(tmp, final)
        if first[0]:
            first[0] = False
            a_published.set()
            b_done.wait(timeout=1.0)  # B cannot finish while A holds the write lock

    monkeypatch.setattr(rs, "publish", slow_publish)
    errors: list[BaseException] = []

    def writer(sha: str, wait: threading.Event | None, done: threading.Event | None) -> None:
        try:
            if wait is not None:
                wait.wait(timeout=5.0)
            RunStore(root).put(make_run(0, seed=int(sha[0], 16), sha=sha))
            if done is not None:
                done.set()
        except BaseException as err:  # pragma: no cover - reported below
            errors.append(err)

    ta = threading.Thread(target=writer, args=("a" * 64, None, None))
    tb = threading.Thread(target=writer, args=("b" * 64, a_published, b_done))
    ta.start()
    tb.start()
    ta.join()
    tb.join()
    assert errors == []
    store = RunStore(root)
    assert store.verify().complete, str(store.verify())
    assert store.get("demo/passive/00").meta.source_sha256 == "b" * 64  # B came last


def test_two_copies_of_one_recording_store_the_first_path_in_any_order(
    sample_recordings: list[Path], tmp_path: Path
) -> None:
    """The same bytes under two names, put in either order (as two workers may finish):
    the store keeps the copy whose path sorts first, as a serial batch does."""
    from dataclasses import replace as dc_replace

    from fieldkit.ingest.pipeline import IngestOptions, ingest_path

    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    for p in (a, b):
        p.write_bytes(sample_recordings[2].read_bytes())
    force = dc_replace(IngestOptions(), force=True)
    kept = []
    for order in ((a, b), (b, a)):
        store = RunStore(tmp_path / f"store-{order[0].stem}")
        for p in order:
            assert ingest_path(p, store, options=force).status == "ok"
        (row,) = store.runs()
        kept.append(Path(row.source_file).name)
    assert kept == ["a.mcap", "a.mcap"]
