"""The field vehicle's calibration to Table 6: bounded, reproducible, honest about misses."""

from __future__ import annotations

import dataclasses

import pytest

from fieldkit.campaign.plan import default_plan
from fieldkit.plant.field import effect_info
from fieldkit.studies.calibrate_vehicle import (
    calibrate_field_vehicle,
    fitted_effects,
    mean_rms,
)


@pytest.fixture(scope="module")
def outcome():  # type: ignore[no-untyped-def]
    base = default_plan()
    plan = dataclasses.replace(base, runs=dataclasses.replace(base.runs, duration_s=8.0))
    return calibrate_field_vehicle(plan, n_runs=1, max_evaluations=3)


def test_fit_stays_in_the_physical_ranges_and_reports_itself(outcome) -> None:  # type: ignore[no-untyped-def]
    names = fitted_effects(outcome.plan)
    assert names
    for name in names:
        lo, hi = effect_info(name).range
        assert lo <= outcome.fitted[name] <= hi
        assert outcome.ranges[name] == (lo, hi)
    # the solver's evaluations and its finite-difference Jacobians
    assert outcome.evaluations <= 3 * (1 + 3 + len(names))
    text = str(outcome)
    for name in names:
        assert f"{name} = " in text
        assert "range [" in text
    assert "[field_vehicle]" in outcome.toml_lines()
    # the misses are what the figures say, against the stated tolerance
    for miss in outcome.misses:
        assert "points" in miss or "%" in miss
    assert len(outcome.to_pandas()) == outcome.evaluations


def test_the_fitted_plan_reproduces_the_reported_figures(outcome) -> None:  # type: ignore[no-untyped-def]
    plan = outcome.plan
    assert set(fitted_effects(plan)) <= set(plan.field_vehicle.on)
    rp = mean_rms(plan, "passive", 1)
    assert tuple(rp) == pytest.approx(outcome.passive, rel=1e-12)
    ra = mean_rms(plan, "afsa-bp-ts", 1)
    assert tuple(100.0 * (1.0 - ra / rp)) == pytest.approx(outcome.improvement, abs=1e-9)
