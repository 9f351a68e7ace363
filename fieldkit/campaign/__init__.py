"""The field campaign: the trial plan (``campaign.toml``), the synthetic campaign, fleets.

* :mod:`.plan`: the plan as frozen dataclasses, :func:`load_plan`, :func:`write_plan`;
* :mod:`.section`: the field section (random ISO 8608 surface and track corrugation);
* :mod:`.thermal`: oil heating over the campaign and its effect on the plant;
* :mod:`.runs`: what differs between runs, one run's simulation;
* :mod:`.daq`: the simulated sensor readings as recording streams;
* :mod:`.faults`: the bad runs on purpose;
* :mod:`.synth`: the recordings, manifest and truth files of each run;
* :mod:`.simulate`: :func:`simulate_campaign`, the per-run task and the stage on an executor;
* :mod:`.fleet`: many sprayers' campaigns.

Derivations and the reading of the paper: ``docs/campaign.md``.
"""

from fieldkit.campaign.daq import sensor_streams
from fieldkit.campaign.plan import (
    CampaignPlan,
    FaultPlan,
    default_plan,
    default_plan_path,
    load_plan,
    plan_from_dict,
    write_plan,
)
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.campaign.synth import CampaignSummary

__all__ = [
    "CampaignPlan",
    "CampaignSummary",
    "FaultPlan",
    "default_plan",
    "default_plan_path",
    "load_plan",
    "plan_from_dict",
    "sensor_streams",
    "simulate_campaign",
    "write_plan",
]
