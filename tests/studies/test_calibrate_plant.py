"""The ``paper`` preset against the paper's passive results (Tables 3 and 4), and the
calibration procedure that produced it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fieldkit.core.errors import ParameterError
from fieldkit.core.paper import TABLE3_PASSIVE, TABLE4_PASSIVE
from fieldkit.plant.params import PlantParams, get_preset
from fieldkit.plant.road.obstacle import table3_inputs
from fieldkit.sim.engine import simulate
from fieldkit.studies.calibrate_plant import (
    calibrate_paper_preset,
    class_d_roads,
    mean_rms,
    obstacle_ptp,
)

PAPER = get_preset("paper")


def _known_plant(jp_kgm2: float, jr_kgm2: float, orifice_m2: float) -> PlantParams:
    """The paper preset with the three calibrated parameters set to known values."""
    return replace(
        PAPER,
        sprayer=replace(PAPER.sprayer, pitch_inertia_kgm2=jp_kgm2, roll_inertia_kgm2=jr_kgm2),
        hps=replace(PAPER.hps, orifice_area_m2=orifice_m2),
    )


def test_table4_passive_row_on_fresh_seeds() -> None:
    # Mean of 8 x 50 s on seeds 100-107, which the calibration (seeds 0-7) never saw. One
    # 50 s road scatters by 3-4 % in RMS, so the mean of 8 by ~1.3 %; the 10 %
    # bound is > 5 sigma.
    roads = class_d_roads(PAPER, list(range(100, 108)))
    got = mean_rms(PAPER, roads)
    for value, target in zip(got, TABLE4_PASSIVE, strict=True):
        assert value == pytest.approx(target, rel=0.10)


def test_table3_passive_obstacle_ptp() -> None:
    # the paper-equivalent obstacle (one-sided 1-cos 0.1 m x 5 m at 10 m/s), ptp over the
    # first 10 s of 20 s; the bound is 15 % (the reading of the obstacle is ours)
    r = simulate(PAPER, table3_inputs("obstacle"))
    for sig, target in zip(("body_acc", "pitch_acc", "roll_acc"), TABLE3_PASSIVE, strict=True):
        assert r.ptp(sig, 0.0, 10.0) == pytest.approx(target, rel=0.15)


def test_literal_obstacle_is_far_below_table3() -> None:
    # the text as printed (both sides, 1 m/s) cannot give Table 3 (docs/paper-readings.md)
    r = simulate(PAPER, table3_inputs("obstacle-literal"))
    assert r.ptp("body_acc", 0.0, 10.0) < 0.05 * TABLE3_PASSIVE[0]
    # symmetric input: no roll, up to round-off of the fused multiply-adds (~1e-16)
    assert r.ptp("roll_acc", 0.0, 10.0) < 1e-12


def test_calibration_recovers_known_parameters() -> None:
    # targets made by a known plant on short runs; start 15-25 % away; the fit must return
    # the known values (the objective is smooth: common random numbers)
    truth = _known_plant(18000.0, 21000.0, 26e-6)
    seeds = (1, 2)
    target = mean_rms(truth, class_d_roads(truth, seeds, duration_s=10.0))
    res = calibrate_paper_preset(
        seeds=seeds, duration_s=10.0, start=PAPER, target=target, rel_tol=1e-4,
        tables=("table4",),
    )  # fmt: skip
    assert res.fitted["pitch_inertia_kgm2"] == pytest.approx(18000.0, rel=0.01)
    assert res.fitted["roll_inertia_kgm2"] == pytest.approx(21000.0, rel=0.01)
    assert res.fitted["orifice_area_m2"] == pytest.approx(26e-6, rel=0.01)
    assert np.all(np.abs(res.relative_error) < 1e-4)
    assert "Jp =" in str(res)
    assert len(res.to_pandas()) == res.iterations + 1


def test_joint_fit_recovers_known_parameters() -> None:
    # the six figures made by a known plant (short runs): the least-squares fit from the
    # shipped preset must return it, every figure met
    truth = _known_plant(17000.0, 24000.0, 24e-6)
    seeds = (1, 2)
    target = mean_rms(truth, class_d_roads(truth, seeds, duration_s=10.0))
    res = calibrate_paper_preset(
        seeds=seeds, duration_s=10.0, start=PAPER, target=target,
        target_table3=obstacle_ptp(truth),
    )  # fmt: skip
    assert res.fitted["pitch_inertia_kgm2"] == pytest.approx(17000.0, rel=0.01)
    assert res.fitted["roll_inertia_kgm2"] == pytest.approx(24000.0, rel=0.01)
    assert res.fitted["orifice_area_m2"] == pytest.approx(24e-6, rel=0.01)
    assert np.all(np.abs(res.relative_error) < 1e-3)
    assert res.achieved_table3 == pytest.approx(obstacle_ptp(truth), rel=1e-3)
    assert "obstacle ptp" in str(res)
    with pytest.raises(ParameterError, match="tables"):
        calibrate_paper_preset(seeds=seeds, duration_s=1.0, tables=("table3",))
