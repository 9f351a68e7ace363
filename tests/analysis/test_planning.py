"""The trial plan: runs per controller for a power (against statsmodels' TTestIndPower)
and for a CI half-width (against the closed form and a Monte Carlo of the estimate)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from statsmodels.stats.power import TTestIndPower

from fieldkit.analysis.planning import (
    PlanSettings,
    format_plan,
    improvement_half_width,
    plan_runs,
    runs_for_half_width,
    runs_for_power,
    two_sample_power,
)
from fieldkit.core.errors import AnalysisError, ParameterError


@pytest.mark.parametrize(
    ("difference", "sd_b", "sd_c", "power", "alpha"),
    [
        (0.0915, 0.06, 0.05, 0.8, 0.05),  # 5 points of a 1.83 m/s^2 passive mean
        (0.046, 0.09, 0.08, 0.8, 0.05),
        (0.02, 0.03, 0.01, 0.9, 0.01),
        (0.5, 0.3, 0.2, 0.8, 0.05),
    ],
)
def test_runs_for_power_matches_statsmodels(
    difference: float, sd_b: float, sd_c: float, power: float, alpha: float
) -> None:
    n = runs_for_power(difference, sd_b, sd_c, power=power, alpha=alpha)
    d = difference / math.sqrt((sd_b**2 + sd_c**2) / 2)
    ref = TTestIndPower().solve_power(
        effect_size=d, alpha=alpha, power=power, ratio=1.0, alternative="two-sided"
    )
    assert abs(n - float(ref)) <= 1.0
    assert n == max(2, math.ceil(float(ref)))


def test_power_curve_matches_statsmodels() -> None:
    n = np.array([2, 5, 10, 40])
    ours = two_sample_power(0.7, n, 0.05)
    ref = [TTestIndPower().power(effect_size=0.7, nobs1=k, alpha=0.05, ratio=1.0) for k in n]
    np.testing.assert_allclose(ours, ref, rtol=1e-6)


def test_half_width_closed_form() -> None:
    mb, sb, mc, sc = 1.83, 0.06, 0.68, 0.03
    r = mc / mb
    se1 = 100 / mb * math.sqrt(sc**2 + r**2 * sb**2)  # SE(I) with one run per group
    # large n: t -> z, half-width -> z se1 / sqrt(n)
    hw = improvement_half_width(mb, sb, mc, sc, [400])[0]
    assert hw == pytest.approx(1.959964 * se1 / 20, rel=2e-3)
    n = runs_for_half_width(mb, sb, mc, sc, 0.25)
    assert n == pytest.approx((1.959964 * se1 / 0.25) ** 2, abs=3)
    # and the t quantile at small n (Welch df)
    u_c, u_b = sc**2 / 5, r**2 * sb**2 / 5
    df = (u_c + u_b) ** 2 / (u_c**2 / 4 + u_b**2 / 4)
    small = improvement_half_width(mb, sb, mc, sc, [5])[0]
    assert small == pytest.approx(stats.t.ppf(0.975, df) * 100 / mb * math.sqrt(u_c + u_b))


def test_half_width_monte_carlo() -> None:
    mb, sb, mc, sc = 1.83, 0.09, 1.60, 0.08
    n = int(runs_for_half_width(mb, sb, mc, sc, 2.0))
    assert improvement_half_width(mb, sb, mc, sc, [n])[0] <= 2.0
    assert improvement_half_width(mb, sb, mc, sc, [n - 1])[0] > 2.0
    rng = np.random.default_rng(8)
    b = rng.normal(mb, sb, (20_000, n)).mean(axis=1)
    c = rng.normal(mc, sc, (20_000, n)).mean(axis=1)
    est = (b - c) / b * 100
    lo, hi = np.percentile(est, [2.5, 97.5])
    assert (hi - lo) / 2 == pytest.approx(2.0, rel=0.06)


def _frame(n: int, seed: int = 0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = [
        {"controller": ctrl, "rms_body_acc": v, "rms_pitch_acc": v / 2, "rms_roll_acc": v}
        for ctrl, mean in (("passive", 1.83), ("bp-ts", 1.66), ("afsa-bp-ts", 0.68))
        for v in rng.normal(mean, 0.05, n)
    ]
    return pd.DataFrame(rows)


def test_plan_runs_frame() -> None:
    df = _frame(6)
    plan = plan_runs(df, controllers=["passive", "bp-ts", "afsa-bp-ts"])
    assert list(plan.controller.unique()) == ["bp-ts", "afsa-bp-ts"]
    assert len(plan) == 6
    row = plan.iloc[0]
    base = df[df.controller == "passive"].rms_body_acc
    mine = df[df.controller == "bp-ts"].rms_body_acc
    assert row.mean_baseline == pytest.approx(base.mean())
    assert row.sd_controller == pytest.approx(mine.std(ddof=1))
    assert row.runs_for_power == runs_for_power(0.05 * base.mean(), base.std(), mine.std())
    assert (row.n_baseline, row.n_controller, row.unit) == (6, 6, "m/s^2")
    text = format_plan(plan, labels={"bp-ts": "BP&T-S"})
    assert text.splitlines()[0].startswith("controller")
    assert "BP&T-S" in text
    assert f"{int(row.runs_for_half_width)}" in text.splitlines()[2]


def test_plan_needs_two_runs_per_controller() -> None:
    df = _frame(6)
    df = df[~((df.controller == "bp-ts") & (df.index % 6 > 0))]
    with pytest.raises(AnalysisError, match=r"at least 2 valid runs.*bp-ts: 1"):
        plan_runs(df)


def test_plan_settings_checked() -> None:
    with pytest.raises(ParameterError, match="power"):
        PlanSettings(power=1.5)
    with pytest.raises(ParameterError, match="half_width_pct"):
        PlanSettings(half_width_pct=0.0)


def test_unreachable_target_is_inf() -> None:
    assert runs_for_half_width(1.0, 1.0, 1.0, 1.0, 0.01, max_runs=50) == math.inf
    plan = plan_runs(_frame(3), settings=PlanSettings(half_width_pct=0.001, max_runs=20))
    assert "> 20" in format_plan(plan)
