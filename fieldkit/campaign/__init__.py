"""The field campaign: the trial plan (``campaign.toml``), the synthetic 20-run campaign and
the calibration of its road section.

* :mod:`.plan`: the plan as frozen dataclasses, :func:`load_plan`, :func:`write_plan`;
* :mod:`.section`: the field section (random ISO 8608 surface + track corrugation);
* :mod:`.thermal`: oil heating over the campaign and its effect on the plant;
* :mod:`.runs`: what differs between runs, one run's simulation;
* :mod:`.faults`: the bad runs on purpose;
* :mod:`.synth`: :func:`simulate_campaign`, the recordings, manifest and truth files;

"""

from fieldkit.campaign.plan import (
    CampaignPlan,
    FaultPlan,
    default_plan,
    default_plan_path,
    load_plan,
    plan_from_dict,
    write_plan,
)
from fieldkit.campaign.synth import TABLE6, TABLE6_PASSIVE, CampaignSummary, simulate_campaign

__all__ = [
    "TABLE6",
    "TABLE6_PASSIVE",
    "CampaignPlan",
    "CampaignSummary",
    "FaultPlan",
    "default_plan",
    "default_plan_path",
    "load_plan",
    "plan_from_dict",
    "simulate_campaign",
    "write_plan",
]
