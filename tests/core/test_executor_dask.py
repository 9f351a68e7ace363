"""The same stages on a Dask LocalCluster (2 workers) give the local pool's bytes."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.campaign import simulate_campaign
from fieldkit.campaign.plan import CampaignPlan
from fieldkit.campaign.simulate import simulate_on
from fieldkit.checks.tasks import metrics_on, observe_on
from fieldkit.core.errors import StoreError
from fieldkit.core.executor import DaskExecutor, ProcessExecutor, SerialExecutor
from fieldkit.ingest.batch import ingest_on
from fieldkit.store import RunStore
from fieldkit.store.fingerprint import store_fingerprint


def tree_digest(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_ingest_identical_to_local_pool(
    dask_executor: DaskExecutor, sample_recordings: list[Path], tmp_path: Path
) -> None:
    broken = tmp_path / "broken.mcap"  # a recording cut to its first 100 bytes
    broken.write_bytes(sample_recordings[0].read_bytes()[:100])
    # a truncated, a good and a dropout recording, and the broken file
    recordings = [sample_recordings[1], sample_recordings[2], sample_recordings[5], broken]
    local, remote = RunStore(tmp_path / "local"), RunStore(tmp_path / "dask")
    with ProcessExecutor(2) as pool:
        a = ingest_on(pool, recordings, local)
    b = ingest_on(dask_executor, recordings, remote)
    assert [(r.source, r.status, r.run_id, r.n_samples) for r in a.reports] == [
        (r.source, r.status, r.run_id, r.n_samples) for r in b.reports
    ]
    assert a.n_ok == 3
    assert [r.usable for r in a.reports] == [False, True, False, False]
    assert a.n_failed == 1  # the broken file: a ``failed`` catalog row in both stores
    fa, fb = store_fingerprint(local), store_fingerprint(remote)
    assert fa.differences(fb) == []
    assert fa.sha256 == fb.sha256
    assert fa.n_runs == 3
    assert len(local.failures()) == 1
    assert local.verify().complete
    assert remote.verify().complete
    # The fingerprint ignores the commit time and nothing else: one changed character in
    # one problem message changes it.
    with local.catalog.transaction() as conn:
        conn.execute("UPDATE runs SET ingested_at = '1999-01-01T00:00:00+00:00'")
    assert store_fingerprint(local).sha256 == fb.sha256
    with local.catalog.transaction() as conn:
        conn.execute("UPDATE problems SET message = message || '.' WHERE rowid = 1")
    assert store_fingerprint(local).differences(fb) == ["catalog content differs"]


def test_metrics_and_observer_identical(
    dask_executor: DaskExecutor, sample_recordings: list[Path], tmp_path: Path
) -> None:
    store = RunStore(tmp_path / "store")
    ingest_on(None, sample_recordings, store)
    here = metrics_on(SerialExecutor(), store)
    there = metrics_on(dask_executor, store)
    pd.testing.assert_frame_equal(here, there, check_exact=True)
    ids = [m.run_id for m in store.runs(usable_only=True)]
    assert list(here.index) == ids
    # Independent reference: RMS about zero of the stored channel, straight from numpy.
    for run_id in ids:
        x = store.get(run_id).data["body_acc"].to_numpy()
        x = x[np.isfinite(x)]
        assert here.loc[run_id, "rms_body_acc"] == pytest.approx(np.sqrt(np.mean(x**2)), rel=1e-12)
    obs_here = observe_on(None, store, ids[:2])
    obs_there = observe_on(dask_executor, store, ids[:2])
    pd.testing.assert_frame_equal(obs_here, obs_there, check_exact=True)
    assert (obs_here.filter(like="rms_vs_") > 0).all().all()


def test_simulate_identical_to_campaign_simulator(
    dask_executor: DaskExecutor, tiny_plan: CampaignPlan, tmp_path: Path
) -> None:
    reference = simulate_campaign(tiny_plan, tmp_path / "ref", seed=5, workers=1)
    summary = simulate_on(dask_executor, tiny_plan, tmp_path / "dask", seed=5)
    assert tree_digest(tmp_path / "ref") == tree_digest(tmp_path / "dask")
    assert summary.runs == reference.runs
    assert len(summary.runs) == 4


def test_task_error_reaches_the_caller(dask_executor: DaskExecutor, tmp_path: Path) -> None:
    store = RunStore(tmp_path / "empty")
    with pytest.raises(StoreError, match=r"run 'nope/passive/00' is not in the store"):
        metrics_on(dask_executor, store, ["nope/passive/00"])
