"""Fixtures of the cluster tests: the committed sample recordings, a tiny campaign plan and a
Dask LocalCluster of 2 worker processes on 127.0.0.1 (always closed)."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import dask
import distributed  # noqa: F401 - loads its config defaults before dask.config.set
import pytest

from fieldkit.campaign import default_plan
from fieldkit.campaign.plan import CampaignPlan
from fieldkit.core.executor import DaskExecutor

SAMPLE_DIR = Path(__file__).resolve().parents[2] / "recordings" / "sample"

SHORT_TIMEOUTS = {
    "distributed.comm.timeouts.connect": "10s",
    "distributed.comm.timeouts.tcp": "30s",  # distributed asserts >= 11 s (keep-alive probes)
    "distributed.scheduler.allowed-failures": 3,
}
"""Short enough that a hung test fails in seconds, long enough for a loaded 2-core box."""


@pytest.fixture(scope="session")
def sample_recordings() -> list[Path]:
    """The six sample recordings (a truncated and a dropout one among them)."""
    paths = sorted(SAMPLE_DIR.glob("*.mcap"))
    assert len(paths) == 6, f"expected 6 sample recordings in {SAMPLE_DIR}"
    return paths


@pytest.fixture(scope="session")
def tiny_plan() -> CampaignPlan:
    """Passive and BP-T-S, 2 runs x 1 s each, no faults: simulated in seconds."""
    p = default_plan()
    runs = dataclasses.replace(
        p.runs, controllers=("passive", "bp-ts"), runs_per_controller=2, duration_s=1.0,
        lead_in_s=0.5,
    )  # fmt: skip
    return dataclasses.replace(p, runs=runs, faults=())


@pytest.fixture(scope="module")
def dask_executor() -> Iterator[DaskExecutor]:
    """A LocalCluster with 2 single-threaded worker processes, closed after the module."""
    with dask.config.set(SHORT_TIMEOUTS), DaskExecutor.local(2, timeout_s=30.0) as ex:
        yield ex
