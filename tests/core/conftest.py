"""Fixtures of the execution tests: a tiny campaign plan (the sample recordings and the Dask
cluster are the suite's fixtures, in ``tests/conftest.py``)."""

from __future__ import annotations

import dataclasses

import pytest

from fieldkit.campaign import default_plan
from fieldkit.campaign.plan import CampaignPlan


@pytest.fixture(scope="session")
def tiny_plan() -> CampaignPlan:
    """Passive and BP-T-S, 2 runs x 1 s each, no faults: simulated in seconds."""
    p = default_plan()
    runs = dataclasses.replace(
        p.runs, controllers=("passive", "bp-ts"), runs_per_controller=2, duration_s=1.0,
        lead_in_s=0.5,
    )  # fmt: skip
    return dataclasses.replace(p, runs=runs, faults=())
