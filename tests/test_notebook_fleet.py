"""notebooks/04_fleet_query.ipynb executed against a small fleet store built in tmp_path.

The notebook's result (mean run RMS of body acceleration per sprayer x controller, from
pyarrow.dataset and checked inside against Dask) is compared with the same numbers computed
through fieldkit's own reader (:meth:`RunStore.get`) and numpy: an independent path through
the store.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
import numpy as np
import pandas as pd
import pytest
from nbclient import NotebookClient

from fieldkit.campaign.fleet import FleetPlan, build_fleet, sprayer_of
from fieldkit.core.executor import ProcessExecutor
from fieldkit.ingest.batch import ingest_on
from fieldkit.store import RunStore

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "04_fleet_query.ipynb"


@pytest.mark.slow
def test_fleet_query_notebook(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    plan = FleetPlan(
        sprayers=2, campaigns_per_sprayer=2, runs_per_controller=1,
        controllers=("passive", "bp-ts"), duration_s=1.5, lead_in_s=0.5,
    )  # fmt: skip
    store = RunStore(tmp_path / "store")
    with ProcessExecutor(2) as ex:
        fleet = build_fleet(plan, tmp_path / "fleet", ex)
        report = ingest_on(ex, fleet.recordings(), store)
    assert report.n_ok == plan.n_runs == 8
    out = tmp_path / "fleet_rms.csv"
    monkeypatch.setenv("FIELDKIT_FLEET_STORE", str(store.root))
    monkeypatch.setenv("FIELDKIT_FLEET_OUT", str(out))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={
        "metadata": {"path": str(tmp_path)}
    }).execute()  # fmt: skip
    got = pd.read_csv(out).set_index(["sprayer", "controller"]).sort_index()

    rows = []
    for meta in store.runs():
        x = store.get(meta.run_id).data["body_acc"].to_numpy()
        x = x[np.isfinite(x)]
        rows.append((sprayer_of(meta.campaign), meta.controller, float(np.sqrt(np.mean(x * x)))))
    ref = pd.DataFrame(rows, columns=["sprayer", "controller", "rms"])
    want = ref.groupby(["sprayer", "controller"])["rms"].agg(["count", "mean"]).sort_index()
    assert list(got.index) == list(want.index)
    assert got["runs"].tolist() == want["count"].tolist() == [2, 2, 2, 2]
    # rtol: the same float64 samples summed in another order (pyarrow vs numpy)
    np.testing.assert_allclose(got["mean"], want["mean"], rtol=1e-12)
