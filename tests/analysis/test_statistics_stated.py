"""Statistics stated right: the permutation test's resolution against brute-force
enumeration and scipy, the decision it drives, the CI method and its reliability
threshold, and Hedges' g's noncentral-t CI."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from fieldkit.analysis.statistics import (
    MIN_RUNS_RELIABLE_CI,
    bootstrap_ci,
    bootstrap_coverage_normal,
    compare_controllers,
    format_p,
    hedges_g,
    hedges_g_ci,
    permutation_resolution,
    permutation_test,
)
from fieldkit.core.errors import ParameterError


def _diff(x: np.ndarray, y: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.asarray(np.mean(x, axis=axis) - np.mean(y, axis=axis))


def _brute_force_min_p(n_a: int, n_b: int, alternative: str) -> float:
    """Smallest two-sided (or one-sided) p over every possible observed labelling of
    distinct values, each p by explicit enumeration of every relabelling."""
    values = np.random.default_rng(n_a * 10 + n_b).permutation(n_a + n_b) + 0.37
    n = values.size
    labellings = [np.array(c) for c in itertools.combinations(range(n), n_a)]

    def stat(idx: np.ndarray) -> float:
        mask = np.zeros(n, bool)
        mask[idx] = True
        return float(values[mask].mean() - values[~mask].mean())

    null = np.array([stat(i) for i in labellings])
    best = 1.0
    for obs in null:
        p_ge = float(np.mean(null >= obs - 1e-12))
        p_le = float(np.mean(null <= obs + 1e-12))
        p = {"greater": p_ge, "less": p_le}.get(alternative, min(1.0, 2 * min(p_ge, p_le)))
        best = min(best, p)
    return best


@pytest.mark.parametrize(("n_a", "n_b"), [(1, 1), (1, 3), (2, 2), (2, 3), (3, 3), (4, 4)])
@pytest.mark.parametrize("alternative", ["two-sided", "greater"])
def test_resolution_matches_brute_force(n_a: int, n_b: int, alternative: str) -> None:
    assert permutation_resolution(n_a, n_b, 9999, alternative) == pytest.approx(  # type: ignore[arg-type]
        _brute_force_min_p(n_a, n_b, alternative), rel=1e-12
    )


def test_two_plus_two_runs_cannot_reach_005() -> None:
    assert permutation_resolution(2, 2) == pytest.approx(1 / 3)
    assert permutation_resolution(3, 3) == pytest.approx(0.1)
    assert permutation_resolution(4, 4) == pytest.approx(2 / 70)


@pytest.mark.parametrize(("n_a", "n_b"), [(2, 2), (3, 4), (5, 5)])
def test_resolution_reached_by_scipy_exact(n_a: int, n_b: int) -> None:
    # the most extreme data: every value of a above every value of b
    a = np.arange(n_a) + 100.0
    b = np.arange(n_b) * 1.0
    ref = stats.permutation_test((a, b), _diff, n_resamples=np.inf, vectorized=True)
    ours = permutation_test(a, b)
    assert ours.exact
    assert ref.pvalue == pytest.approx(permutation_resolution(n_a, n_b), rel=1e-12)
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-12)


def test_resolution_monte_carlo_matches_scipy() -> None:
    a = np.arange(10) + 100.0
    b = np.arange(10) * 1.0
    assert math.comb(20, 10) > 999
    ref = stats.permutation_test(
        (a, b), _diff, n_resamples=999, vectorized=True, rng=np.random.default_rng(0)
    )
    assert ref.pvalue == pytest.approx(permutation_resolution(10, 10, 999), rel=1e-12)
    assert permutation_resolution(10, 10, 999) == pytest.approx(2 / 1000)
    assert permutation_resolution(10, 10, 999, "less") == pytest.approx(1 / 1000)
    assert permutation_test(a, b, n_resamples=999).p_value == pytest.approx(2 / 1000)


def test_resolution_errors() -> None:
    with pytest.raises(ParameterError, match="alternative"):
        permutation_resolution(2, 2, 99, "sideways")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match=">= 1 run"):
        permutation_resolution(0, 2)


def test_two_runs_per_group_say_n_too_small() -> None:
    res = compare_controllers([1.80, 1.90], [1.20, 1.25], n_resamples=999)
    assert res.p_min == pytest.approx(1 / 3)
    assert not res.can_reach_significance
    assert res.decision == "n too small"
    assert not res.significant
    assert res.p_text == "permutation p = 0.33 (smallest attainable 0.33 with 2 + 2 runs)"
    assert res.ci_method.endswith(", indicative")
    assert not res.ci_reliable
    row = res.to_pandas().iloc[0]
    assert (row["test"], row["decision"]) == ("permutation", "n too small")
    assert row["p"] == row["p_permutation"]
    assert row["p_min"] == pytest.approx(1 / 3)


def test_twenty_runs_decide_by_permutation() -> None:
    rng = np.random.default_rng(5)
    res = compare_controllers(rng.normal(1.83, 0.06, 20), rng.normal(1.50, 0.06, 20))
    assert res.decision == "significant"
    assert res.significant
    assert res.p_text == "permutation p < 0.001"
    assert res.p_min == pytest.approx(2 / 10000)
    assert res.ci_method == "bootstrap BCa"
    same = compare_controllers(rng.normal(1.83, 0.06, 20), rng.normal(1.83, 0.06, 20))
    assert same.decision == "not significant"
    assert same.p_text.startswith("permutation p = ")


def test_format_p() -> None:
    assert format_p(0.0002) == "< 0.001"
    assert format_p(0.013) == "= 0.013"
    assert format_p(1 / 3) == "= 0.33"
    assert format_p(1.0) == "= 1"


def test_reliability_threshold_from_coverage() -> None:
    # the threshold is the first n whose nominal 95 % bootstrap CI covers >= 90 %
    assert bootstrap_coverage_normal(MIN_RUNS_RELIABLE_CI - 1) < 0.90
    assert bootstrap_coverage_normal(MIN_RUNS_RELIABLE_CI) >= 0.90
    # n = 2: P(|t_1| < 1.96 / sqrt(2)) = 2 atan(1.386) / pi
    assert bootstrap_coverage_normal(2) == pytest.approx(2 * math.atan(1.959964 / 2**0.5) / math.pi)
    # Monte Carlo of the interval the formula describes: mean +- z s_ddof0 / sqrt(n)
    rng = np.random.default_rng(2)
    n = 4
    x = rng.standard_normal((200_000, n))
    half = 1.959964 * x.std(axis=1, ddof=0) / math.sqrt(n)
    covered = float(np.mean(np.abs(x.mean(axis=1)) <= half))
    assert covered == pytest.approx(bootstrap_coverage_normal(n), abs=0.004)


def test_bootstrap_coverage_of_the_real_bootstrap() -> None:
    # fieldkit's bootstrap CI of a mean of 5 normal values, 300 trials: ~0.85, not 0.95
    rng = np.random.default_rng(4)
    hits = sum(
        bootstrap_ci(rng.standard_normal(5), n_resamples=999, seed=i, method="percentile").contains(
            0.0
        )
        for i in range(300)
    )
    assert hits / 300 == pytest.approx(bootstrap_coverage_normal(5), abs=0.06)
    assert hits / 300 < 0.93


def test_bca_falls_back_to_percentile_and_says_so() -> None:
    # the median of a sample of mostly ties: BCa's acceleration is 0 / 0
    ci = bootstrap_ci([1.0, 1.0, 1.0, 1.0, 2.0], statistic=np.median, n_resamples=999)
    assert ci.method == "percentile"
    assert math.isfinite(ci.low)
    assert math.isfinite(ci.high)


def test_hedges_g_ci_against_large_sample_approximation() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.normal(0.5, 1.0, 400), rng.normal(0.0, 1.0, 400)
    ci = hedges_g_ci(a, b)
    g = hedges_g(a, b)
    assert ci.estimate == g
    assert ci.method == "noncentral t"
    # Hedges & Olkin (1985): SE(g) ~ sqrt((n_a + n_b) / (n_a n_b) + g^2 / (2 (n_a + n_b)))
    se = math.sqrt(800 / 400**2 + g * g / 1600)
    assert ci.low == pytest.approx(g - 1.959964 * se, abs=0.01)
    assert ci.high == pytest.approx(g + 1.959964 * se, abs=0.01)
    mirrored = hedges_g_ci(b, a)
    assert mirrored.low == pytest.approx(-ci.high, rel=1e-6)


def test_hedges_g_ci_coverage_small_n() -> None:
    rng = np.random.default_rng(11)
    delta, n, sims = 1.0, 6, 150
    hits = 0
    j = math.exp(math.lgamma(5) - math.lgamma(4.5)) / math.sqrt(5)  # J at m = 10
    for _ in range(sims):
        ci = hedges_g_ci(rng.normal(delta, 1.0, n), rng.normal(0.0, 1.0, n))
        hits += ci.low <= delta * j <= ci.high
    # exact 95 % coverage for d; binomial sd at 150 draws ~ 0.018
    assert 0.89 <= hits / sims <= 0.995


def test_hedges_g_ci_of_a_huge_effect_from_few_runs_falls_back_to_the_normal_approximation() -> (
    None
):
    # 2 + 2 runs 1 m/s^2 apart with a spread of 0.005: g ~ 130, far where scipy's noncentral t
    # gives NaN; the interval is the large-sample one and still brackets g
    a, b = [1.84, 1.83], [0.68, 0.681]
    ci = hedges_g_ci(a, b)
    g = hedges_g(a, b)
    assert ci.method == "normal approximation"
    se = math.sqrt(4 / 4 + g * g / 8)
    assert ci.low == pytest.approx(g - 1.959964 * se, rel=1e-6)
    assert ci.high == pytest.approx(g + 1.959964 * se, rel=1e-6)
