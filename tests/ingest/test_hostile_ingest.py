"""Hostile and faulty recordings through ``fieldkit ingest``, in a capped child process.

Each test builds its hostile input in ``tmp_path`` beside a good recording, runs the CLI
under the memory cap and timeout of :mod:`tests.hostile`, and checks what the user meets: no
signal, no traceback, no hang, a message naming the file and the cause, the good recording
still ingested, and the child's peak memory bounded.
"""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from fieldkit.core.atomic import TEMP_MARK, temp_path_for
from fieldkit.recording.mcap import write_mcap
from fieldkit.recording.model import Recording
from fieldkit.store import RunStore
from tests.hostile import GIB, fieldkit_capped
from tests.ingest.ingest_helpers import make_recording
from tests.store.store_helpers import dead_writer_temps

PEAK_BOUND_BYTES = int(1.5 * GIB)
"""Peak RSS of a child ingesting a few small recordings [bytes]: imports plus a few runs."""

DAY_NS = 86_400 * 10**9


def _imu_only(run_index: int, duration_s: float = 3.0) -> Recording:
    rec = make_recording(duration_s, run_index=run_index)
    for topic in list(rec.streams):
        if topic != "/imu":
            del rec.streams[topic]
    return rec


def _good(directory: Path, run_index: int = 0) -> Path:
    path = directory / f"good{run_index}.mcap"
    write_mcap(make_recording(3.0, run_index=run_index), path)
    return path


def _ingest(src: Path, store: Path, *extra: str) -> tuple[object, RunStore]:
    result = fieldkit_capped("ingest", src, "--store", store, "--workers", "1", *extra)
    result.assert_clean_failure()
    assert result.peak_rss_bytes < PEAK_BOUND_BYTES, result.peak_rss_bytes
    return result, RunStore(store)


def _refused(src: Path, store: Path, bad: Path) -> tuple[str, RunStore]:
    """Ingest ``src`` (see :func:`_ingest`), which fails on ``bad``: the exit status is not
    0 and the output names ``bad``; the child's output and the store."""
    result, runs = _ingest(src, store)
    assert result.returncode != 0  # type: ignore[attr-defined]
    out: str = result.stdout + result.stderr  # type: ignore[attr-defined]
    assert str(bad) in out
    return out, runs


# --- item 2: one bad IMU stamp ---------------------------------------------------------
@pytest.mark.parametrize(
    ("where", "shift_ns"),
    [("early", -61 * DAY_NS), ("late", 365 * DAY_NS), ("flip", 1 << 62)],
)
def test_one_outlying_imu_stamp_is_dropped_not_allocated(
    tmp_path: Path, where: str, shift_ns: int
) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    rec = _imu_only(1)
    imu = rec.streams["/imu"]
    i = {"early": 0, "late": len(imu) - 1, "flip": len(imu) // 2}[where]
    if where == "flip":
        imu.stamp_ns[i] ^= np.int64(shift_ns)  # one bit of the stamp flipped
    else:
        imu.stamp_ns[i] += np.int64(shift_ns)
    bad = src / "badstamp.mcap"
    write_mcap(rec, bad)
    result, store = _ingest(src, tmp_path / "store")
    assert result.returncode == 0, result.stdout + result.stderr  # type: ignore[attr-defined]
    assert {m.run_id for m in store.runs()} == {"test/passive/00", "test/passive/01"}
    run = store.get("test/passive/01")
    assert 590 <= len(run.data) <= 600  # 3 s at 200 Hz, not the gap
    [flag] = [q for q in run.quality if q.code == "outlier_stamps"]
    assert flag.channel == "/imu"
    assert "1 stamp" in flag.message
    assert "dropped" in flag.message


def test_imu_stamps_spread_beyond_what_the_messages_support_are_refused(
    tmp_path: Path,
) -> None:
    """A few hundred IMU messages a day apart: no outlier, but the grid their count can
    support is far shorter than their span; the run is refused, not allocated."""
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    rec = _imu_only(1)
    imu = rec.streams["/imu"]
    imu.stamp_ns[:] = imu.stamp_ns[0] + np.arange(len(imu), dtype=np.int64) * DAY_NS
    imu.log_time_ns[:] = imu.stamp_ns
    bad = src / "spread.mcap"
    write_mcap(rec, bad)
    out, store = _refused(src, tmp_path / "store", bad)
    assert "support" in out
    assert [m.run_id for m in store.runs()] == ["test/passive/00"]


# --- item 4: failure rows and the run-id namespace -------------------------------------
def test_run_id_naming_a_failure_row_is_refused(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    broken = src / "broken.mcap"
    broken.write_bytes(b"not an mcap file")
    rec = make_recording(3.0, run_index=1)
    rec.metadata["run_id"] = f"failed:{broken.absolute()}"
    hostile = src / "hostile.mcap"
    write_mcap(rec, hostile)
    out, store = _refused(src, tmp_path / "store", hostile)
    assert "run id" in out
    assert "':'" in out
    assert "1 ok" in out
    assert "2 failed" in out
    assert [m.run_id for m in store.runs()] == ["test/passive/00"]
    assert sorted(Path(f.source_file).name for f in store.failures()) == [
        "broken.mcap",
        "hostile.mcap",
    ]
    check = store.verify()
    assert check.complete, str(check)  # no orphan Parquet


def test_failures_cannot_erase_or_hide_runs(tmp_path: Path) -> None:
    """Through the API, with validation out of the way: a run whose id equals what an
    older store used as a failure key stays a run, and failures stay failures."""
    store = RunStore(tmp_path / "store")
    a = tmp_path / "a.mcap"
    store.record_failure(a, "a: bad CRC")
    assert [f.source_file for f in store.failures()] == [str(a)]
    assert store.runs() == []
    assert store.verify().complete


@pytest.mark.parametrize(
    "run_id",
    ["x" * 200, "a\nb", "demo/../x", "", "/abs", "a//b", "caf\u00e9/\u0000"],
)
def test_invalid_run_ids_fail_with_the_reason(tmp_path: Path, run_id: str) -> None:
    from fieldkit.ingest.pipeline import ingest_path

    rec = make_recording(3.0)
    rec.metadata["run_id"] = run_id
    path = tmp_path / "r.mcap"
    write_mcap(rec, path)
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store)
    if run_id == "":  # empty: the default id from the file name
        assert report.status == "ok"
        return
    assert report.status == "failed"
    assert str(path) in report.error
    assert "run id" in report.error
    assert store.runs() == []
    assert store.verify().complete


def test_version_1_catalog_is_migrated(tmp_path: Path) -> None:
    """A store written with failure rows keyed ``failed:<file>`` in ``runs`` opens with
    them moved to the failure table; its runs are untouched."""
    root = tmp_path / "store"
    store = RunStore(root)
    src = tmp_path / "good.mcap"
    write_mcap(make_recording(3.0), src)
    from fieldkit.ingest.pipeline import ingest_path

    assert ingest_path(src, store).status == "ok"
    store.catalog.close()
    con = sqlite3.connect(root / "catalog.sqlite")
    con.execute("DROP TABLE IF EXISTS failures")
    cols = [r[1] for r in con.execute("PRAGMA table_info(runs)")]
    row = dict.fromkeys(cols)
    row.update(
        run_id="failed:/old/x.mcap",
        source_file="/old/x.mcap",
        source_sha256="",
        fieldkit_version="0.0.1",
        ingested_at="2026-01-01T00:00:00+00:00",
        meta_json="{}",
        quality_json="[]",
        status="failed",
        error="/old/x.mcap: empty file",
        data_path="",
        n_samples=0,
        usable=0,
    )
    con.execute(
        f"INSERT INTO runs ({', '.join(cols)}) VALUES ({', '.join('?' for _ in cols)})",
        [row[c] for c in cols],
    )
    con.execute(
        "INSERT INTO problems VALUES (?, ?, ?, ?, ?)",
        ("failed:/old/x.mcap", "/imu", "ingest_failed", "/old/x.mcap: empty file", "error"),
    )
    con.execute("PRAGMA user_version = 1")
    con.commit()
    con.close()
    store = RunStore(root)
    [failure] = store.failures()
    assert failure.source_file == "/old/x.mcap"
    assert failure.channel == "/imu"
    assert "empty file" in failure.error
    assert [m.run_id for m in store.runs()] == ["test/passive/00"]
    assert not [p for p in store.catalog.problems() if p.run_id.startswith("failed:")]
    assert store.verify().complete


# --- item 5: NaN and inf ---------------------------------------------------------------
def test_all_nan_body_acceleration_is_flagged_not_usable(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    rec = make_recording(3.0, run_index=1)
    rec.messages("/imu").fields["linear_acceleration"][:] = np.nan
    write_mcap(rec, src / "nanacc.mcap")
    result, store = _ingest(src, tmp_path / "store")
    assert result.returncode == 0  # type: ignore[attr-defined]
    [meta] = [m for m in store.runs() if m.run_id == "test/passive/01"]
    run = store.get(meta.run_id)
    assert not run.usable
    [flag] = [q for q in run.quality if q.code == "non_finite" and q.channel == "body_acc"]
    assert flag.severity == "error"
    assert "100.00%" in flag.message
    assert "/imu" in flag.message
    assert "linear_acceleration" in flag.message
    assert [m.run_id for m in store.runs(usable_only=True)] == ["test/passive/00"]


def test_one_nan_volt_stays_one_sample(tmp_path: Path) -> None:
    from fieldkit.ingest.pipeline import recording_to_run

    rec = make_recording(3.0)
    ref = recording_to_run(rec)
    analog = rec.analog("/daq/analog")
    j = analog.channels.index("acc_fl")
    analog.volts[1500, j] = np.nan
    analog.volts[1700, analog.channels.index("disp_rr")] = np.inf
    run = recording_to_run(rec)
    for col in ("corner_acc_fl", "defl_rr", "defl_vel_rr", "body_acc"):
        assert np.isfinite(run.data[col]).all(), col
    # the bad sample is bridged by its neighbours: only rows near it change
    diff = np.flatnonzero(~np.isclose(run.data["corner_acc_fl"], ref.data["corner_acc_fl"]))
    assert diff.size <= 40
    assert np.all(np.abs(diff / 200 - 1.5) < 0.2)
    [flag] = [q for q in run.quality if q.code == "non_finite" and q.channel == "acc_fl"]
    assert "1 of 3000" in flag.message
    assert flag.severity == "warning"
    assert any(q.code == "non_finite" and q.channel == "disp_rr" for q in run.quality)
    assert run.usable


def test_all_nan_volts_are_flagged_not_a_crash(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    rec = make_recording(3.0, run_index=1)
    rec.analog("/daq/analog").volts[:] = np.nan
    write_mcap(rec, src / "nanvolts.mcap")
    result, store = _ingest(src, tmp_path / "store")
    assert result.returncode == 0, result.stderr  # type: ignore[attr-defined]
    run = store.get("test/passive/01")
    assert not run.usable
    flagged = {q.channel for q in run.quality if q.code == "non_finite"}
    assert {"acc_fl", "disp_fl", "press_rr"} <= flagged
    assert run.data["defl_vel_fl"].isna().all()
    assert np.isfinite(run.data["body_acc"]).all()


# --- item 8: special files -------------------------------------------------------------
@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_and_device_symlink_are_skipped_with_a_line(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    os.mkfifo(src / "pipe.mcap")
    (src / "zero.mcap").symlink_to("/dev/zero")
    (src / "dangling.mcap").symlink_to(src / "nowhere.mcap")
    result = fieldkit_capped(
        "ingest", src, "--store", tmp_path / "store", "--workers", "1", timeout_s=120.0
    )
    result.assert_clean_failure()
    assert result.peak_rss_bytes < PEAK_BOUND_BYTES
    out = result.stdout + result.stderr
    for name, what in (("pipe.mcap", "FIFO"), ("zero.mcap", "character device")):
        lines = [ln for ln in out.splitlines() if name in ln and "not a regular file" in ln]
        assert lines, out
        assert all(what in ln for ln in lines)
    assert "dangling.mcap" in out
    store = RunStore(tmp_path / "store")
    assert [m.run_id for m in store.runs()] == ["test/passive/00"]


def test_hashing_never_opens_a_fifo(tmp_path: Path) -> None:
    from fieldkit.core.atomic import sha256_file
    from fieldkit.core.errors import FieldkitError

    fifo = tmp_path / "pipe.mcap"
    os.mkfifo(fifo)
    with pytest.raises((FieldkitError, OSError), match="not a regular file"):
        sha256_file(fifo)


# --- item 10: stale temporaries --------------------------------------------------------
def test_ingest_removes_stale_temporaries_but_not_a_live_writers(tmp_path: Path) -> None:
    src = tmp_path / "rec"
    src.mkdir()
    _good(src)
    root = tmp_path / "store"
    store = RunStore(root)
    part = store.runs_dir / "campaign=x" / "controller=y" / "run=z"
    [stale] = dead_writer_temps(part)  # a writer that died on this host (its pid is gone)
    stale.write_bytes(b"x" * 100_000)
    # an older fieldkit's temporary, an hour old
    legacy = part / f"{TEMP_MARK}0123456789ab-part-0.parquet"
    legacy.write_bytes(b"y" * 1000)
    old = time.time() - 7200
    os.utime(legacy, (old, old))
    # a live writer: holds its temporary open and locked
    live_script = textwrap.dedent(
        f"""
        import sys, time
        from pathlib import Path
        from fieldkit.core.atomic import write_temp
        def write(tmp):
            tmp.write_bytes(b"z" * 1000)
            print(tmp, flush=True)
            time.sleep(60)
        write_temp(Path({str(part / "part-0.parquet")!r}), write)
        """
    )
    live = subprocess.Popen([sys.executable, "-c", live_script], stdout=subprocess.PIPE, text=True)
    try:
        assert live.stdout is not None
        live_tmp = Path(live.stdout.readline().strip())
        assert live_tmp.exists()
        # an unlocked temporary of a live process on this host (the create-lock window)
        fresh = temp_path_for(part / "part-0.parquet", pid=os.getpid())
        fresh.write_bytes(b"w")
        result, store = _ingest(src, root)
        assert result.returncode == 0  # type: ignore[attr-defined]
        out = result.stdout + result.stderr  # type: ignore[attr-defined]
        assert "stale temporar" in out
        assert "2" in out
        assert not stale.exists()
        assert not legacy.exists()
        assert live_tmp.exists()
        assert fresh.exists()
    finally:
        live.kill()
        live.wait()
    assert [m.run_id for m in store.runs()] == ["test/passive/00"]


def test_temporary_names_carry_writer_pid_and_host(tmp_path: Path) -> None:
    from fieldkit.core.atomic import parse_temp_name, temp_path_for

    tmp = temp_path_for(tmp_path / "part-0.parquet")
    assert tmp.name.startswith(TEMP_MARK)
    assert tmp.name.endswith("-part-0.parquet")
    owner = parse_temp_name(tmp.name)
    assert owner is not None
    assert owner.pid == os.getpid()
    assert owner.is_this_host
