"""The per-run tasks of the checks and the stages built from them, on any
:class:`~fieldkit.core.executor.Executor`.

* :func:`metrics_on`: one task per stored run, its RMS and ISO 2631-1 values (records
  returned, nothing written);
* :func:`observe_on`: one task per stored run, the Kalman observer's summary;
* :func:`~fieldkit.checks.run_checks.checks_on` (beside the checks it runs): one task per
  run, the observer or replay row of a report.

Each task is a module-level function of one picklable argument, pure given it (the same
argument gives the same result on whatever worker it runs), and results come back in item
order. The other stages' tasks are :func:`fieldkit.campaign.simulate.simulate_on` and
:func:`fieldkit.ingest.batch.ingest_on`; the rules every task follows (and why a store
written by them is the same whatever the executor) are in ``docs/ingest.md``. Workers
reach the store by path: on a cluster of several machines they must see the same file
system at the same paths.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from fieldkit.core.executor import Executor, map_runs

if TYPE_CHECKING:  # the stages' own modules are imported where used: importing
    # this module stays light (pool and Dask workers start fast)
    import pandas as pd


from fieldkit.store.runstore import RunStore, worker_store


# --- metrics -----------------------------------------------------------------------------
@dataclass(frozen=True)
class RunItem:
    """One stored run, by store root and run id, with the settings of the analysis."""

    store_root: str
    run_id: str
    settings: Any = None
    """The task's settings (a :class:`~fieldkit.analysis.field.FieldSettings` for metrics,
    the plant preset name for the observer), None for the defaults."""


def metrics_task(item: RunItem) -> dict[str, float | int | str]:
    """RMS and ISO 2631-1 values of one stored run
    (:func:`fieldkit.analysis.field.run_metrics`)."""
    from fieldkit.analysis.field import FieldSettings, run_metrics

    run = worker_store(item.store_root).get(item.run_id)
    return run_metrics(run, item.settings or FieldSettings())


def _run_ids(store: RunStore, run_ids: Sequence[str] | None, usable_only: bool) -> list[str]:
    if run_ids is not None:
        return list(run_ids)
    return [m.run_id for m in store.runs(usable_only=usable_only)]


def metrics_on(
    executor: Executor | None,
    store: RunStore,
    run_ids: Sequence[str] | None = None,
    settings: Any = None,
    *,
    usable_only: bool = True,
) -> pd.DataFrame:
    """Per-run metrics of stored runs, one task per run; a table in run order.

    Parameters
    ----------
    executor
        Where the runs are analysed (None: this process).
    store
        The run store.
    run_ids
        Runs to analyse; None: every stored run (ordered by campaign, controller, index).
    settings
        :class:`~fieldkit.analysis.field.FieldSettings` (None: the defaults).
    usable_only
        With ``run_ids=None``: skip runs with an error-severity quality flag.

    Returns
    -------
    pandas.DataFrame
        One row per run, indexed by run id; columns as
        :func:`fieldkit.analysis.field.run_metrics` (units in ``RUN_METRIC_UNITS``).
    """
    import pandas as pd

    root = str(store.root.absolute())
    ids = _run_ids(store, run_ids, usable_only)
    records = map_runs(executor, metrics_task, [RunItem(root, r, settings) for r in ids])
    frame = pd.DataFrame.from_records(records)
    return frame.set_index("run_id") if len(frame) else frame


# --- observer ----------------------------------------------------------------------------
def observe_task(item: RunItem) -> dict[str, float | str]:
    """Kalman observer over one stored run; the RMS of each estimate [SI].

    ``item.settings`` names the plant preset (None: the run's ``sprayer`` metadata, else
    ``"paper"``). Dropouts are bridged (``gaps="interpolate"``).
    """
    import numpy as np

    from fieldkit.checks.observe import observe_run
    from fieldkit.control.observer_result import OUTPUT_NAMES
    from fieldkit.plant.params import get_preset

    run = worker_store(item.store_root).get(item.run_id)
    preset = item.settings or str(run.meta.extra.get("sprayer", "paper"))
    result = observe_run(run, get_preset(preset), gaps="interpolate")
    est = np.asarray(result.estimate, dtype=np.float64)
    rec: dict[str, float | str] = {"run_id": item.run_id, "controller": run.meta.controller}
    for i, name in enumerate(OUTPUT_NAMES):
        col = est[:, i]
        col = col[np.isfinite(col)]
        rec[f"rms_{name}"] = float(np.sqrt(np.mean(col * col))) if col.size else float("nan")
    return rec


def observe_on(
    executor: Executor | None,
    store: RunStore,
    run_ids: Sequence[str] | None = None,
    preset: str | None = None,
    *,
    usable_only: bool = True,
) -> pd.DataFrame:
    """The observer over stored runs, one task per run: RMS of each estimate, in run order.

    Parameters
    ----------
    executor, store, run_ids, usable_only
        As for :func:`metrics_on`.
    preset
        Plant preset of the observer's model (None: each run's ``sprayer`` metadata).
    """
    import pandas as pd

    root = str(store.root.absolute())
    ids = _run_ids(store, run_ids, usable_only)
    records = map_runs(executor, observe_task, [RunItem(root, r, preset) for r in ids])
    frame = pd.DataFrame.from_records(records)
    return frame.set_index("run_id") if len(frame) else frame
