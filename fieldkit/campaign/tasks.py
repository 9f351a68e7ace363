"""The campaign's per-run task: one run of a plan simulated, recorded and written, on any
:class:`~fieldkit.core.executor.Executor`; pure given its item (same item, same bytes)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from fieldkit.core.executor import Executor

if TYPE_CHECKING:
    from fieldkit.campaign.plan import CampaignPlan
    from fieldkit.campaign.runs import RunSpec
    from fieldkit.campaign.synth import CampaignSummary


@dataclass(frozen=True)
class SimulateItem:
    """One run to simulate: the plan, the run's draws and the campaign directory."""

    plan: CampaignPlan
    spec: RunSpec
    out_dir: str

    def __str__(self) -> str:
        return f"run {self.spec.run_id} of campaign {self.out_dir}"


def simulate_task(item: SimulateItem) -> dict[str, Any]:
    """Simulate, record and write one run (:func:`fieldkit.campaign.synth.run_one`); its
    manifest entry."""
    from fieldkit.campaign.synth import run_one

    return run_one(item.plan, item.spec, item.out_dir)


def prepare_campaign(
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
) -> tuple[CampaignPlan, list[SimulateItem]]:
    """The plan as simulated, written to ``out_dir/campaign.toml``, and one
    :class:`SimulateItem` per run in trial order
    (:func:`fieldkit.campaign.synth.prepare_campaign`)."""
    from fieldkit.campaign.synth import prepare_campaign as prepare

    p, specs = prepare(plan, out_dir, seed, runs)
    return p, [SimulateItem(p, s, str(out_dir)) for s in specs]


def finish_campaign(
    plan: CampaignPlan, out_dir: str | Path, entries: Sequence[dict[str, Any]], seconds: float
) -> CampaignSummary:
    """Write ``manifest.json`` (:func:`fieldkit.campaign.synth.write_manifest`)."""
    from fieldkit.campaign.synth import write_manifest

    return write_manifest(plan, out_dir, entries, seconds)


def simulate_on(
    executor: Executor | None,
    plan: CampaignPlan | str | Path | None,
    out_dir: str | Path,
    seed: int | None = None,
    runs: int | None = None,
    *,
    progress: bool | None = None,
) -> CampaignSummary:
    """:func:`fieldkit.campaign.simulate_campaign` with its runs on ``executor``
    (``fieldkit campaign simulate --cluster/--scheduler``); the same bytes in every file,
    all or nothing (:func:`fieldkit.campaign.synth.simulate_into`).

    Parameters
    ----------
    executor
        Where the runs are simulated (None: this process).
    plan, out_dir, seed, runs, progress
        As for :func:`fieldkit.campaign.simulate_campaign`.
    """
    from fieldkit.campaign.synth import simulate_into

    return simulate_into(executor, plan, out_dir, seed, runs, progress=progress)
