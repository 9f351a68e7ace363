"""The report's per-run observer and replay checks on a Dask cluster equal the local ones."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from fieldkit.analysis.selection import select_best_runs
from fieldkit.checks.run_checks import run_checks
from fieldkit.core.executor import DaskExecutor
from fieldkit.ingest.batch import ingest_on
from fieldkit.store import RunStore
from fieldkit.store.runstore import runs_from_store

SAMPLE = Path(__file__).resolve().parents[2] / "recordings" / "sample"


def test_checks_on_a_cluster_equal_the_local_checks(
    dask_executor: DaskExecutor, sample_recordings: list[Path], tmp_path: Path
) -> None:
    store = RunStore(tmp_path / "store")
    ingest_on(None, sample_recordings, store)
    runs = runs_from_store(store)
    selected = select_best_runs(runs).selected
    local = run_checks(runs, selected, campaign_dir=SAMPLE)
    remote = run_checks(runs, selected, campaign_dir=SAMPLE, executor=dask_executor, store=store)
    assert len(local.observer) == sum(r.usable for r in runs) > 0
    assert "er_sprung_pct" in local.observer.columns  # the sample holds ground truth
    assert len(local.replay) == sum(r.usable and r.meta.controller != "passive" for r in runs)
    assert (local.replay["error"] == "").all()
    # replayed == logged controller; the replay's valve driver is the design model's, whose
    # charged oil differs from the field vehicle's (its pump cannot feed the rated flow):
    # 0.81 on the sample
    assert (local.replay["mean_correlation"] > 0.75).all()
    pd.testing.assert_frame_equal(local.observer, remote.observer)
    pd.testing.assert_frame_equal(local.replay, remote.replay)
    pd.testing.assert_frame_equal(local.closed_loop, remote.closed_loop)
