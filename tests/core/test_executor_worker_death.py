"""A worker killed mid-ingest: its tasks are re-run, no run is lost or duplicated."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import dask
import pytest

from fieldkit.core.executor import DaskExecutor, SerialExecutor
from fieldkit.ingest.batch import BatchReport, ingest_on
from fieldkit.store import RunStore
from fieldkit.store.fingerprint import store_fingerprint
from tests.dask_helpers import SHORT_TIMEOUTS


def _kill_a_busy_worker(ex: DaskExecutor, store: RunStore, deadline_s: float) -> int:
    """Once a run is committed, SIGKILL a worker that holds a task; its pid (0: none)."""
    pids = ex.worker_pids()
    t_end = time.monotonic() + deadline_s
    while time.monotonic() < t_end:
        if store.catalog.rows(status="ok"):
            busy = [w for w, keys in ex.client.processing().items() if keys and w in pids]
            if busy:
                os.kill(pids[busy[0]], signal.SIGKILL)
                return pids[busy[0]]
        time.sleep(0.005)
    return 0


@pytest.mark.slow
def test_killed_worker_loses_and_duplicates_nothing(
    sample_recordings: list[Path], tmp_path: Path
) -> None:
    # Each recording twice under another name: 12 tasks, so that the kill lands while
    # several are still queued or running.
    recordings = []
    for i, src in enumerate(sample_recordings * 2):
        dst = tmp_path / "rec" / f"{i:02d}-{src.name}"
        dst.parent.mkdir(exist_ok=True)
        dst.write_bytes(src.read_bytes())
        recordings.append(dst)
    reference = RunStore(tmp_path / "reference")
    # Two copies of one recording carry one run id: the reference must see the same
    # conflicts, so it ingests them in the same (item) order, in this process.
    ref_report = ingest_on(SerialExecutor(), recordings, reference)

    store = RunStore(tmp_path / "store")
    result: dict[str, BatchReport] = {}
    with dask.config.set(SHORT_TIMEOUTS), DaskExecutor.local(2, retries=2, timeout_s=30.0) as ex:
        # warm the workers up (imports) before the clock matters
        ex.client.run(lambda: __import__("fieldkit.ingest.pipeline") and os.getpid())
        worker = threading.Thread(
            target=lambda: result.setdefault("r", ingest_on(ex, recordings, store))
        )
        worker.start()
        killed = _kill_a_busy_worker(ex, store, deadline_s=60.0)
        worker.join(timeout=120.0)
        assert not worker.is_alive()
        assert killed, "no worker was busy after the first commit: nothing was killed"
        assert killed not in ex.worker_pids().values()  # the nanny started a new process
    report = result["r"]
    assert [r.run_id for r in report.reports] == [r.run_id for r in ref_report.reports]
    assert {r.status for r in report.reports} <= {"ok", "skipped", "failed"}
    store.remove_stale_temps()  # a write killed before its rename leaves a hidden temp
    check = store.verify()
    assert check.consistent, str(check)
    ids = [m.run_id for m in store.runs()]
    assert len(ids) == len(set(ids)) == 6
    parquet = sorted(store.runs_dir.rglob("*.parquet"))
    assert len(parquet) == 6  # one file per run: nothing duplicated, nothing orphaned
    assert store_fingerprint(store).differences(store_fingerprint(reference)) == []
