"""The field vehicle's calibration to Table 6: bounded, reproducible, honest about misses."""

from __future__ import annotations

import dataclasses

import pytest

from fieldkit.campaign.plan import default_plan
from fieldkit.core.errors import ParameterError
from fieldkit.plant.field import effect_info
from fieldkit.plant.params import get_preset
from fieldkit.studies.calibrate_vehicle import (
    calibrate_field_vehicle,
    fitted_effects,
    mean_rms,
)


@pytest.fixture(scope="module")
def outcome():  # type: ignore[no-untyped-def]
    base = default_plan()
    plan = dataclasses.replace(base, runs=dataclasses.replace(base.runs, duration_s=8.0))
    return calibrate_field_vehicle(plan, n_runs=1, max_evaluations=3, harmonics=(2, 3))


def test_fit_stays_in_the_physical_ranges_and_reports_itself(outcome) -> None:  # type: ignore[no-untyped-def]
    names = fitted_effects(outcome.plan)
    assert names
    for name in names:
        lo, hi = effect_info(name).range
        assert lo <= outcome.fitted[name] <= hi
        assert outcome.ranges[name] == (lo, hi)
    # the solver's evaluations and its finite-difference Jacobians, one fit per harmonic
    assert outcome.evaluations <= 2 * 3 * (1 + 3 + len(names))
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


def test_the_corrugation_is_the_harmonic_that_misses_least(outcome) -> None:  # type: ignore[no-untyped-def]
    """One fit per harmonic of the wheelbase; the kept one has the least cost, and its
    wavelength is in the plan and in the TOML lines."""
    assert set(outcome.harmonic_costs) == {2, 3}
    assert outcome.harmonic == min(outcome.harmonic_costs, key=outcome.harmonic_costs.get)
    wheelbase = get_preset(outcome.plan.sprayer.preset).sprayer.wheelbase_m
    wavelength = outcome.plan.section.corrugation.wavelength_m
    assert wavelength == pytest.approx(wheelbase / outcome.harmonic, rel=1e-12)
    assert outcome.fitted["corrugation_wavelength_m"] == wavelength
    assert f"wavelength_m = {wavelength!r}" in outcome.toml_lines()
    assert "(kept)" in str(outcome)


@pytest.mark.parametrize("bad", [(), (0,), (2.5,)])
def test_bad_harmonics_are_refused(bad) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ParameterError, match="harmonics"):
        calibrate_field_vehicle(default_plan(), harmonics=bad)
