"""The field-section calibration: the default plan reproduces Table 6's passive row."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fieldkit.campaign.plan import default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.core.paper import TABLE6_PASSIVE
from fieldkit.studies.calibrate_section import calibrate_field_section, passive_rms


@pytest.mark.slow
def test_default_plan_passive_runs_match_table6_within_10_percent() -> None:
    """Six fault-free 50 s passive runs with a campaign seed the calibration never saw.

    Runs over the one section scatter by ~2-4 % in RMS (other start and lateral offsets,
    speeds, oil temperatures), so the mean of six is good to ~2 %, well inside 10 %.
    """
    plan = default_plan().with_seed(99)
    specs = [s for s in plan_runs(plan) if s.controller == "passive" and not s.faults][:6]
    rms = np.array([simulate_run(plan, s).rms() for s in specs])
    mean = rms.mean(axis=0)
    for value, target in zip(mean, TABLE6_PASSIVE, strict=True):
        assert value == pytest.approx(target, rel=0.10)
    # and the ratios the paper's field data show, which a plain ISO road does not give
    assert mean[1] / mean[0] == pytest.approx(0.923 / 1.831, rel=0.10)
    assert mean[2] / mean[0] == pytest.approx(0.358 / 1.831, rel=0.10)


@pytest.mark.slow
def test_calibration_recovers_the_fit_from_a_perturbed_start() -> None:
    """Start 40 % rougher with no corrugation correlation; Newton comes back to the target.

    A short plan (20 s runs, 2 runs) keeps it fast; the fit must meet its tolerance.
    """
    base = default_plan()
    sec = base.section
    plan = dataclasses.replace(
        base,
        runs=dataclasses.replace(base.runs, duration_s=20.0),
        section=dataclasses.replace(
            sec,
            roughness_gd_n0_m3=sec.roughness_gd_n0_m3 * 1.4,
            corrugation=dataclasses.replace(sec.corrugation, left_right_correlation=0.0),
        ),
    )
    result = calibrate_field_section(plan, n_runs=2, rel_tol=0.01)
    assert result.iterations >= 1
    assert max(abs(e) for e in result.relative_error) < 0.01
    assert passive_rms(result.plan, 2) == pytest.approx(result.achieved, rel=1e-12)
    assert "roughness_gd_n0_m3 =" in str(result)
    assert list(result.to_pandas()["iteration"]) == list(range(result.iterations + 1))


def test_shipped_plan_holds_the_joint_fit_it_documents() -> None:
    """The default plan holds ``fieldkit campaign calibrate``'s result (4 runs; the section
    fitted with the field vehicle, docs/field.md): its passive runs within 5 % of Table 6
    and the figures the plan's header states."""
    from fieldkit.core.paper import TABLE6_PASSIVE
    from fieldkit.studies.calibrate_vehicle import mean_rms

    plan = default_plan()
    rp = mean_rms(plan, "passive", 4)
    ra = mean_rms(plan, "afsa-bp-ts", 4)
    assert np.all(np.abs(rp / np.asarray(TABLE6_PASSIVE) - 1.0) < 0.05)
    assert tuple(rp) == pytest.approx((1.831, 0.926, 0.356), abs=1e-3)
    assert tuple(100.0 * (1.0 - ra / rp)) == pytest.approx((18.1, 22.9, 28.2), abs=0.05)
