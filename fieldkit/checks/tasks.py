"""The per-run tasks and the stages built from them, on any :class:`~.executor.Executor`.

Each task is a module-level function of one picklable argument, pure given it: the same
argument gives the same result and writes the same bytes, on whatever worker it runs, so
that a task whose worker died can be re-run (see :mod:`fieldkit.core.executor`).

========================  ===================================  ===========================
stage                     task (one item)                      writes
========================  ===================================  ===========================
:func:`simulate_on`       one run of a campaign plan           its recording and truth file
:func:`ingest_on`         one recording                        its run in the store
:func:`metrics_on`        one stored run: RMS and ISO 2631-1   nothing (records returned)
:func:`observe_on`        one stored run: Kalman observer      nothing (summary returned)
========================  ===================================  ===========================

Deterministic output. Results come back in item order and everything written from them
(the campaign's ``manifest.json``, the metrics table) is written by the caller in that
order. Store writes happen in the workers, one run per task; a run's Parquet file depends
only on its recording, and its catalog row only on the recording and the fieldkit version
(plus ``ingested_at``, the wall-clock time of the write, and the SQLite row order, which
:func:`fieldkit.store.fingerprint.store_fingerprint` leaves out).

Workers reach the store and the recordings by path: on a cluster of several machines they
must see the same file system at the same paths.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fieldkit.core.executor import Executor, map_runs

if TYPE_CHECKING:  # the stages' own modules are imported where used: importing
    # fieldkit.cluster stays light (pool and Dask workers start fast)
    import pandas as pd

    from fieldkit.store.runstore import RunStore

from fieldkit.store.runstore import worker_store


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


# --- observer and replay checks of a report -----------------------------------------------
@dataclass(frozen=True)
class CheckItem:
    """One per-run check of :mod:`fieldkit.checks.run_checks`: a stored run, which check
    (``"observer"`` or ``"replay"``), the plant preset, the actuator and the truth file."""

    store_root: str
    run_id: str
    check: str
    plant_preset: str = "paper"
    actuator: str = "valve"
    truth: str | None = None


def check_task(item: CheckItem) -> dict[str, object]:
    """Run one check (:func:`fieldkit.checks.run_checks.observer_row` or
    :func:`~fieldkit.checks.run_checks.replay_row`) on a stored run."""
    from fieldkit.checks.run_checks import observer_row, replay_row
    from fieldkit.plant.params import get_preset

    run = worker_store(item.store_root).get(item.run_id)
    plant = get_preset(item.plant_preset)
    if item.check == "observer":
        return observer_row(run, plant, Path(item.truth) if item.truth else None)
    return replay_row(run, plant, item.actuator)


def checks_on(
    executor: Executor | None,
    store: RunStore,
    observer_ids: Sequence[str],
    replay_ids: Sequence[str],
    *,
    plant_preset: str = "paper",
    actuator: str = "valve",
    truth: dict[str, str] | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The report's observer and open-loop replay checks, one task per run, in run order:
    the observer table and the replay table of :func:`fieldkit.checks.run_checks`."""
    import pandas as pd

    root = str(store.root.absolute())
    items = [
        CheckItem(root, r, "observer", plant_preset, actuator, (truth or {}).get(r))
        for r in observer_ids
    ] + [CheckItem(root, r, "replay", plant_preset, actuator) for r in replay_ids]
    rows = map_runs(executor, check_task, items)
    n = len(observer_ids)
    return pd.DataFrame(rows[:n]), pd.DataFrame(rows[n:])
