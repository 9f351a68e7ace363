"""The campaign's per-run task (one run of a plan simulated, recorded and written; pure
given its item: same item, same bytes) and the stage :func:`simulate_on` that runs a whole
campaign of them on any :class:`~fieldkit.core.executor.Executor`."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fieldkit.campaign.split import write_split
from fieldkit.campaign.synth import (
    DEFAULT_WORKERS,
    SAMPLE_SEED,
    CampaignSummary,
    resolve_plan,
    run_one,
    sample_plan,
    staged_campaign,
    write_manifest,
)
from fieldkit.campaign.synth import prepare_campaign as _prepare_specs
from fieldkit.core.errors import ParameterError
from fieldkit.core.executor import Executor, SerialExecutor, executor_from_options

if TYPE_CHECKING:
    from fieldkit.campaign.plan import CampaignPlan
    from fieldkit.campaign.runs import RunSpec


@dataclass(frozen=True)
class SimulateItem:
    """One run to simulate: the plan, the run's draws and the campaign directory."""

    plan: CampaignPlan
    spec: RunSpec
    out_dir: str
    split_loggers: bool = False
    """Write the run as separate DAQ, IMU and CAN files (:mod:`fieldkit.campaign.split`)."""

    def __str__(self) -> str:
        return f"run {self.spec.run_id} of campaign {self.out_dir}"


def simulate_task(item: SimulateItem) -> dict[str, Any]:
    """Simulate, record and write one run (:func:`fieldkit.campaign.synth.run_one`); its
    manifest entry."""
    write = write_split if item.split_loggers else None
    return run_one(item.plan, item.spec, item.out_dir, write=write)


def prepare_campaign(
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
    *,
    split_loggers: bool = False,
) -> tuple[CampaignPlan, list[SimulateItem]]:
    """The plan as simulated, written to ``out_dir/campaign.toml``, and one
    :class:`SimulateItem` per run in trial order
    (:func:`fieldkit.campaign.synth.prepare_campaign`)."""
    p, specs = _prepare_specs(plan, out_dir, seed, runs)
    return p, [SimulateItem(p, s, str(out_dir), split_loggers) for s in specs]


def simulate_on(
    executor: Executor | None,
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
    *,
    progress: bool | None = None,
    split_loggers: bool = False,
) -> CampaignSummary:
    """Simulate a campaign into ``out_dir`` with one task per run on ``executor`` (None:
    this process): the stage of ``fieldkit campaign simulate`` and of
    :func:`fieldkit.campaign.simulate_campaign`. The same bytes in every file on every
    executor; all or nothing (:func:`fieldkit.campaign.synth.staged_campaign`).

    Parameters
    ----------
    executor
        Where the runs are simulated (a single run: in this process when the executor is a
        local pool, :meth:`~fieldkit.core.executor.Executor.for_tasks`).
    plan, out_dir, seed, runs, progress
        As for :func:`fieldkit.campaign.simulate_campaign`.
    split_loggers
        Write each run as a DAQ TDMS, an IMU MCAP and a CAN BLF on their own clocks with a
        run manifest (:func:`fieldkit.campaign.split.write_split`) instead of one file.

    Raises
    ------
    FieldkitError
        A run failed (the message names it and says that ``out_dir`` was left as it was).
    """
    from fieldkit.core.progress import run_progress

    tic = time.perf_counter()
    out = Path(out_dir)
    resolved = resolve_plan(plan)  # a bad plan fails here, before anything is written
    with staged_campaign(out.absolute()) as stage:
        p, items = prepare_campaign(resolved, stage, seed, runs, split_loggers=split_loggers)
        ex = (executor or SerialExecutor()).for_tasks(len(items))
        with run_progress([i.spec.run_id for i in items], "simulate", enabled=progress) as done:
            entries = ex.map(simulate_task, items, on_done=done)
        summary = write_manifest(p, stage, entries, time.perf_counter() - tic)
    return dataclasses.replace(summary, out_dir=out)


def simulate_campaign(
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
    workers: int | None = None,
    *,
    progress: bool | None = None,
) -> CampaignSummary:
    """Simulate a whole campaign into ``out_dir`` (the ``fieldkit campaign simulate``
    command), all or nothing (see the module docstring).

    Parameters
    ----------
    plan
        A plan, a path to a ``campaign.toml``, or None for the default plan
        (``paper-field``).
    out_dir
        Directory for ``campaign.toml``, the recordings, ``manifest.json`` and ``truth/``.
    seed
        Campaign seed (run-to-run variation); None takes the plan's. The section's own seed
        is part of the plan and does not change with it.
    runs
        Runs per controller; None takes the plan's (the first ``runs`` of each series are
        simulated; faults planned on later runs are dropped).
    workers
        Processes in the pool; None uses ``min(DEFAULT_WORKERS, cpu count)``; 1 runs in
        this process.
    progress
        Show a progress bar on stderr; None: when stderr is a terminal.

    Returns
    -------
    CampaignSummary

    Raises
    ------
    ParameterError
        An invalid plan (naming its file and key), bad ``runs`` or ``workers``.
    FieldkitError
        A run failed (the message names it).
    """

    if workers is not None and workers < 1:
        raise ParameterError(f"simulate_campaign: workers = {workers} must be >= 1")
    p = resolve_plan(plan)  # a bad plan fails here, before any worker starts
    # the same stage as ``--cluster``: identical bytes on every executor
    with executor_from_options(workers=workers, default_workers=DEFAULT_WORKERS) as ex:
        return simulate_on(ex, p, out_dir, seed, runs, progress=progress)


def simulate_sample(out_dir: str | Path) -> CampaignSummary:
    """Rebuild the committed sample campaign (``fieldkit campaign sample DIR``)."""
    return simulate_campaign(sample_plan(), out_dir, SAMPLE_SEED)
