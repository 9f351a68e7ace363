"""A synthetic fleet: many sprayers x many campaigns x short runs, from the campaign simulator.

A dealer or a research institute holds the data of many machines. :class:`FleetPlan` says
how many sprayers, campaigns per sprayer, controllers and runs per campaign, and how long a
run is; :func:`fleet_plans` turns it into one :class:`~fieldkit.campaign.CampaignPlan` per
campaign, all from the shipped default plan (the paper's field trial) with what differs
between machines and days:

* each sprayer works its own field: its own road section (section seed) and its own surface
  roughness, ``Gd(n0)`` drawn log-uniformly in :attr:`FleetPlan.roughness_gd_n0_m3`
  (ISO 8608 class C mean 256e-6 m^3 to class D mean 1024e-6 m^3 by default);
* each campaign is one day: its own campaign seed (speed, offsets, sensor noise and bias)
  and its own start date, ``start_date + campaign`` days, the sprayer's shift starting
  ``sprayer`` minutes after 07:00 UTC;
* no deliberate faults (the default plan's bad runs belong to its 20-run series).

Names. Campaign ``<sprayer>-c<campaign:02d>`` with sprayer ``sp<index:03d>``, e.g.
``sp007-c03``; run ids ``sp007-c03/passive/01``. The store partitions by campaign, so the
sprayer is the campaign name's first part (:func:`sprayer_of`); every run also carries it
in its metadata's operator notes.

Layout of a fleet directory (:func:`build_fleet`)::

    FLEET/fleet.json                the plan and the campaigns (sorted keys, no timing)
    FLEET/<campaign>/               one campaign directory each, as
                                    fieldkit.campaign.simulate_campaign writes it

Every seed derives from :attr:`FleetPlan.seed` through ``numpy.random.SeedSequence``: the
same plan gives the same bytes in every file, on any executor.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from fieldkit.campaign.plan import CampaignPlan, default_plan
from fieldkit.campaign.simulate import SimulateItem, prepare_campaign, simulate_task
from fieldkit.campaign.synth import CampaignSummary, write_manifest
from fieldkit.core.atomic import NEW_FILE_MODE, atomic_write_bytes
from fieldkit.core.errors import ParameterError
from fieldkit.core.executor import Executor, map_runs

FLEET_FILE = "fleet.json"
"""The fleet's description inside its directory."""
SPRAYER_PREFIX = "sp"
"""Sprayer names are ``sp000``, ``sp001``, ..."""


@dataclass(frozen=True)
class FleetPlan:
    """How big the fleet is and how its runs look."""

    sprayers: int = 12
    """Machines in the fleet."""
    campaigns_per_sprayer: int = 7
    """Campaigns (days) per machine."""
    runs_per_controller: int = 4
    """Runs of each controller per campaign."""
    controllers: tuple[str, ...] = ("passive", "bp-ts", "afsa-bp-ts")
    """Controllers driven in every campaign (:data:`fieldkit.control.registry.NAMES`)."""
    duration_s: float = 5.0
    """Logged duration of each run [s] (short runs: the paper's are 50 s)."""
    lead_in_s: float = 1.0
    """Driving before the logged window [s]."""
    roughness_gd_n0_m3: tuple[float, float] = (256e-6, 1024e-6)
    """Range of each sprayer's field roughness Gd(n0) at n0 = 0.1 1/m [m^3] (log-uniform)."""
    start_date: dt.date = dt.date(2024, 5, 1)
    """Day of every sprayer's first campaign."""
    seed: int = 0
    """Seed of everything that differs between sprayers and campaigns."""

    def __post_init__(self) -> None:
        for name in ("sprayers", "campaigns_per_sprayer", "runs_per_controller"):
            if getattr(self, name) < 1:
                raise ParameterError(f"FleetPlan.{name} = {getattr(self, name)} must be >= 1")
        if not self.controllers:
            raise ParameterError("FleetPlan.controllers: give at least one controller")
        if not self.duration_s > 0 or self.lead_in_s < 0:
            raise ParameterError(
                f"FleetPlan: duration_s = {self.duration_s} must be > 0 and lead_in_s = "
                f"{self.lead_in_s} >= 0 [s]"
            )
        lo, hi = self.roughness_gd_n0_m3
        if not 0 < lo <= hi:
            raise ParameterError(
                f"FleetPlan.roughness_gd_n0_m3 = {self.roughness_gd_n0_m3}: need 0 < low <= high"
            )
        if self.seed < 0:
            raise ParameterError(f"FleetPlan.seed = {self.seed} must be >= 0")

    @property
    def runs_per_campaign(self) -> int:
        """Runs in each campaign."""
        return self.runs_per_controller * len(self.controllers)

    @property
    def n_campaigns(self) -> int:
        """Campaigns in the fleet."""
        return self.sprayers * self.campaigns_per_sprayer

    @property
    def n_runs(self) -> int:
        """Runs in the fleet."""
        return self.n_campaigns * self.runs_per_campaign

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (what ``fleet.json`` holds under ``plan``)."""
        out = dataclasses.asdict(self)
        out["controllers"] = list(self.controllers)
        out["roughness_gd_n0_m3"] = list(self.roughness_gd_n0_m3)
        out["start_date"] = self.start_date.isoformat()
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FleetPlan:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
        d["controllers"] = tuple(d["controllers"])
        d["roughness_gd_n0_m3"] = tuple(d["roughness_gd_n0_m3"])
        d["start_date"] = dt.date.fromisoformat(d["start_date"])
        return cls(**d)


def sprayer_name(index: int) -> str:
    """Name of sprayer ``index`` (``sp007``)."""
    return f"{SPRAYER_PREFIX}{index:03d}"


def campaign_name(sprayer: int, campaign: int) -> str:
    """Name of a fleet campaign (``sp007-c03``)."""
    return f"{sprayer_name(sprayer)}-c{campaign:02d}"


def sprayer_of(campaign: str) -> str:
    """The sprayer of a fleet campaign name (``"sp007-c03"`` -> ``"sp007"``).

    Raises
    ------
    ParameterError
        Not a fleet campaign name.
    """
    head, sep, _ = campaign.partition("-c")
    if not sep or not head.startswith(SPRAYER_PREFIX) or not head[len(SPRAYER_PREFIX) :].isdigit():
        raise ParameterError(
            f"campaign {campaign!r} is not a fleet campaign name (sp<NNN>-c<NN>, e.g. sp007-c03)"
        )
    return head


def fleet_plans(fleet: FleetPlan, base: CampaignPlan | None = None) -> list[CampaignPlan]:
    """One campaign plan per sprayer and campaign, sprayer-major (see the module docstring).

    Parameters
    ----------
    fleet
        The fleet.
    base
        Plan every campaign starts from (default: :func:`fieldkit.campaign.default_plan`).
    """
    base = base or default_plan()
    lo, hi = fleet.roughness_gd_n0_m3
    runs = dataclasses.replace(
        base.runs,
        controllers=fleet.controllers,
        runs_per_controller=fleet.runs_per_controller,
        duration_s=fleet.duration_s,
        lead_in_s=fleet.lead_in_s,
    )
    plans: list[CampaignPlan] = []
    for s in range(fleet.sprayers):
        rng = np.random.default_rng(np.random.SeedSequence([fleet.seed, s]))
        gd = float(math.exp(rng.uniform(math.log(lo), math.log(hi))))
        section = dataclasses.replace(
            base.section,
            seed=int(rng.integers(0, 2**31 - 1)),
            roughness_gd_n0_m3=float(f"{gd:.6g}"),  # written to campaign.toml: keep it short
        )
        for c in range(fleet.campaigns_per_sprayer):
            crng = np.random.default_rng(np.random.SeedSequence([fleet.seed, s, c]))
            day = fleet.start_date + dt.timedelta(days=c)
            start = dt.datetime(day.year, day.month, day.day, 7, 0, tzinfo=dt.UTC)
            info = dataclasses.replace(
                base.campaign,
                name=campaign_name(s, c),
                seed=int(crng.integers(0, 2**31 - 1)),
                start_time=start + dt.timedelta(minutes=s),
                operator_notes=f"fleet sprayer {sprayer_name(s)}, campaign {c}",
            )
            plans.append(
                dataclasses.replace(
                    base, campaign=info, section=section, runs=runs, faults=(), source="<fleet>"
                )
            )
    return plans


@dataclass(frozen=True)
class FleetSummary:
    """What :func:`build_fleet` made."""

    root: Path
    """The fleet directory."""
    plan: FleetPlan
    campaigns: tuple[CampaignSummary, ...]
    """One summary per campaign, sprayer-major."""
    wall_time_s: float = float("nan")
    """Time the simulation took [s] (not in ``fleet.json``)."""

    @property
    def n_runs(self) -> int:
        """Runs simulated."""
        return sum(len(c.runs) for c in self.campaigns)

    def recordings(self) -> list[Path]:
        """Every recording of the fleet, campaign by campaign in trial order."""
        return [c.out_dir / e["file"] for c in self.campaigns for e in c.runs]

    def to_pandas(self) -> pd.DataFrame:
        """One row per run: sprayer, campaign and the campaign's manifest columns."""
        frames = []
        for c in self.campaigns:
            f = c.to_pandas()
            f.insert(0, "campaign", c.plan.campaign.name)
            f.insert(0, "sprayer", sprayer_of(c.plan.campaign.name))
            frames.append(f)
        return pd.concat(frames)

    def __str__(self) -> str:
        p = self.plan
        return (
            f"fleet {self.root}: {p.sprayers} sprayers x {p.campaigns_per_sprayer} campaigns "
            f"x {p.runs_per_campaign} runs of {p.duration_s:g} s = {self.n_runs} runs"
        )


def build_fleet(
    fleet: FleetPlan, out_dir: str | Path, executor: Executor | None = None
) -> FleetSummary:
    """Simulate every run of the fleet into ``out_dir`` (one task per run on ``executor``).

    The runs of all campaigns form one list of tasks (so that the workers stay busy across
    campaign boundaries); each campaign's ``manifest.json`` is written once its runs are in.

    Parameters
    ----------
    fleet
        The fleet.
    out_dir
        Fleet directory (created).
    executor
        Where the runs are simulated (None: this process).
    """
    tic = time.perf_counter()
    root = Path(out_dir)
    root.mkdir(parents=True, exist_ok=True)
    prepared: list[tuple[CampaignPlan, Path, list[SimulateItem]]] = []
    for plan in fleet_plans(fleet):
        out = root / plan.campaign.name
        p, items = prepare_campaign(plan, out)
        prepared.append((p, out, items))
    flat = [item for _, _, items in prepared for item in items]
    entries = map_runs(executor, simulate_task, flat)
    campaigns: list[CampaignSummary] = []
    at = 0
    for p, out, items in prepared:
        mine = entries[at : at + len(items)]
        at += len(items)
        campaigns.append(write_manifest(p, out, mine, float("nan")))
    description = {
        "plan": fleet.to_dict(),
        "campaigns": [c.plan.campaign.name for c in campaigns],
        "n_runs": sum(len(c.runs) for c in campaigns),
    }
    text = json.dumps(description, indent=1, sort_keys=True) + "\n"
    atomic_write_bytes(root / FLEET_FILE, text.encode("utf-8"), durable=False, mode=NEW_FILE_MODE)
    return FleetSummary(root, fleet, tuple(campaigns), time.perf_counter() - tic)


def load_fleet(out_dir: str | Path) -> FleetSummary:
    """Read a fleet directory written by :func:`build_fleet`.

    Raises
    ------
    ParameterError
        No ``fleet.json`` (or a campaign directory of it is missing).
    """
    root = Path(out_dir)
    path = root / FLEET_FILE
    if not path.exists():
        raise ParameterError(f"{path}: no fleet description; is {root} a fleet directory?")
    data = json.loads(path.read_text(encoding="utf-8"))
    campaigns = tuple(CampaignSummary.from_dir(root / name) for name in data["campaigns"])
    return FleetSummary(root, FleetPlan.from_dict(data["plan"]), campaigns)


def fleet_subset(summary: FleetSummary, n_runs: int) -> list[Path]:
    """The first ``n_runs`` recordings of a fleet (whole campaigns first, sprayer-major).

    Raises
    ------
    ParameterError
        More runs than the fleet holds.
    """
    paths: Sequence[Path] = summary.recordings()
    if not 1 <= n_runs <= len(paths):
        raise ParameterError(
            f"fleet {summary.root}: asked for {n_runs} runs, it holds {len(paths)}"
        )
    return list(paths[:n_runs])
