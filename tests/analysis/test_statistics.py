"""Statistics over runs: bootstrap coverage, tests against scipy and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from fieldkit.analysis.metrics import improvement_rate
from fieldkit.analysis.statistics import (
    bootstrap_ci,
    cohens_d,
    compare_controllers,
    hedges_g,
    improvement_ci,
    paired_permutation_test,
    permutation_test,
    summarize,
    welch_t_test,
)
from fieldkit.core.errors import AnalysisError, ParameterError


def test_bootstrap_ci_coverage_on_normal_samples() -> None:
    # 300 seeded experiments of 20 runs from N(1.8, 0.2^2): the 95 % CI of the mean should
    # hold the true mean in ~95 % of them. The percentile/BCa bootstrap undercovers slightly
    # at n = 20 (~93-94 %) and 300 trials give a binomial std of 1.3 %: accept 0.90..0.98.
    rng = np.random.default_rng(123)
    hits = 0
    trials = 300
    for i in range(trials):
        x = rng.normal(1.8, 0.2, size=20)
        ci = bootstrap_ci(x, n_resamples=999, seed=i)
        hits += ci.contains(1.8)
    assert 0.90 <= hits / trials <= 0.98


def test_bootstrap_ci_matches_normal_theory_for_large_n() -> None:
    # n = 400: the CI of the mean approaches mean +- z_0.975 s / sqrt(n) (CLT).
    x = np.random.default_rng(7).normal(0.0, 1.0, size=400)
    ci = bootstrap_ci(x, n_resamples=4999, seed=1, method="percentile")
    half = stats.norm.ppf(0.975) * x.std(ddof=1) / math.sqrt(x.size)
    # 5 % of the half-width: Monte-Carlo error of 4999 resamples plus the 1/n bias of the
    # bootstrap variance.
    assert ci.low == pytest.approx(x.mean() - half, abs=0.05 * half)
    assert ci.high == pytest.approx(x.mean() + half, abs=0.05 * half)


def test_bootstrap_is_deterministic_and_seeded() -> None:
    x = np.random.default_rng(0).normal(size=15)
    a = bootstrap_ci(x, seed=5, n_resamples=500)
    b = bootstrap_ci(x, seed=5, n_resamples=500)
    c = bootstrap_ci(x, seed=6, n_resamples=500)
    assert (a.low, a.high) == (b.low, b.high)
    assert (a.low, a.high) != (c.low, c.high)


def test_bootstrap_custom_statistic_and_degenerate_sample() -> None:
    x = np.random.default_rng(3).normal(5.0, 1.0, size=30)
    ci = bootstrap_ci(x, np.median, n_resamples=999, seed=0)
    assert ci.estimate == pytest.approx(float(np.median(x)))
    assert ci.low < ci.estimate < ci.high
    flat = bootstrap_ci(np.full(8, 1.5))
    assert (flat.low, flat.high, flat.method) == (1.5, 1.5, "degenerate")


def test_improvement_ci_estimate_and_coverage() -> None:
    # True improvement of the means: (1.831 - 1.496) / 1.831 = 18.3 %. 200 experiments of
    # 20 + 20 runs with a 5 % run-to-run spread; coverage within 0.88..0.99 (binomial std 1.5 %
    # plus the bootstrap's small-sample undercoverage).
    true = improvement_rate(1.831, 1.496)
    rng = np.random.default_rng(99)
    hits = 0
    trials = 200
    for i in range(trials):
        p = rng.normal(1.831, 0.09, size=20)
        a = rng.normal(1.496, 0.075, size=20)
        ci = improvement_ci(p, a, n_resamples=999, seed=i)
        assert ci.estimate == pytest.approx(improvement_rate(p.mean(), a.mean()), rel=1e-12)
        hits += ci.contains(true)
    assert 0.88 <= hits / trials <= 0.99


ALTERNATIVES = ("two-sided", "greater", "less")


def _normal_pair(
    seed: int, a: tuple[float, float, int], b: tuple[float, float, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Two normal samples, ``a`` then ``b`` = (mean, std, size), from one seeded generator."""
    rng = np.random.default_rng(seed)
    return rng.normal(a[0], a[1], size=a[2]), rng.normal(b[0], b[1], size=b[2])


@pytest.mark.parametrize("alt", ALTERNATIVES)
def test_welch_t_test_equals_scipy(alt: str) -> None:
    a, b = _normal_pair(8, (1.83, 0.10, 18), (1.70, 0.05, 13))
    ours = welch_t_test(a, b, alternative=alt)  # type: ignore[arg-type]
    ref = stats.ttest_ind(a, b, equal_var=False, alternative=alt)
    assert ours.statistic == pytest.approx(ref.statistic, rel=1e-12)
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-10)
    assert ours.df == pytest.approx(ref.df, rel=1e-12)


@pytest.mark.parametrize("alt", ALTERNATIVES)
def test_permutation_test_exact_equals_scipy(alt: str) -> None:
    # 6 + 6 runs: C(12, 6) = 924 relabellings, enumerated by both.
    a, b = _normal_pair(21, (1.0, 0.2, 6), (0.8, 0.2, 6))
    ours = permutation_test(a, b, alternative=alt)  # type: ignore[arg-type]
    ref = stats.permutation_test(
        (a, b),
        lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis),
        permutation_type="independent",
        n_resamples=np.inf,
        alternative=alt,
        vectorized=True,
    )
    assert ours.exact
    assert ours.n_resamples == 924
    assert ours.statistic == pytest.approx(ref.statistic, rel=1e-12)
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-12)


def test_permutation_test_monte_carlo_agrees_with_t_test_and_is_seeded() -> None:
    # 20 + 20 normal runs: the permutation and t-test p-values agree closely (both test the
    # difference of means); Monte-Carlo error of 9999 relabellings at p ~ 0.03 is ~0.002.
    a, b = _normal_pair(17, (1.0, 0.3, 20), (0.8, 0.3, 20))
    perm = permutation_test(a, b, seed=4)
    assert not perm.exact
    t = stats.ttest_ind(a, b)
    assert perm.p_value == pytest.approx(t.pvalue, abs=0.01)
    assert permutation_test(a, b, seed=4).p_value == perm.p_value


def test_effect_sizes_closed_form() -> None:
    a = np.array([1.0, 2.0, 3.0, 4.0])
    b = np.array([0.0, 1.0, 2.0])
    # pooled variance ((3)(5/3) + (2)(1)) / 5 = 7/5; d = (2.5 - 1) / sqrt(1.4).
    d = 1.5 / math.sqrt(1.4)
    assert cohens_d(a, b) == pytest.approx(d, rel=1e-12)
    # Hedges' J ~ 1 - 3 / (4 m - 1), m = 5: the approximation is good to ~1e-3 here.
    assert hedges_g(a, b) == pytest.approx(d * (1 - 3 / 19), rel=2e-3)


def test_compare_controllers_on_synthetic_runs() -> None:
    rng = np.random.default_rng(2024)
    passive = rng.normal(1.831, 0.06, size=20)
    afsa = rng.normal(1.496, 0.06, size=20)
    same = rng.normal(1.831, 0.06, size=20)
    res = compare_controllers(passive, afsa, metric="body_acc rms", controller="afsa-bp-ts")
    assert res.significant
    assert res.improvement.low < res.improvement.estimate < res.improvement.high
    assert res.improvement.contains(improvement_rate(1.831, 1.496))
    assert res.hedges_g > 0  # controller lower = better = positive
    row = res.to_pandas().iloc[0]
    assert row["controller"] == "afsa-bp-ts"
    assert row["n_baseline"] == 20
    assert row["p_welch"] == res.welch.p_value
    null = compare_controllers(passive, same, metric="body_acc rms", seed=1)
    assert null.improvement.contains(0.0)


def test_summarize() -> None:
    x = np.array([1.0, 2.0, 4.0, 8.0])
    s = summarize(x, name="pitch_acc rms", n_resamples=999)
    assert (s.n, s.mean, s.median, s.min, s.max) == (4, 3.75, 3.0, 1.0, 8.0)
    assert s.std == pytest.approx(np.std(x, ddof=1))
    assert s.to_dict()["ci_low"] == s.ci.low


def test_errors() -> None:
    with pytest.raises(AnalysisError, match="at least 2 needed"):
        bootstrap_ci([1.0])
    with pytest.raises(ParameterError, match="confidence must be in"):
        bootstrap_ci([1.0, 2.0], confidence=95)
    with pytest.raises(ParameterError, match="unknown bootstrap method 'bca'"):
        bootstrap_ci([1.0, 2.0], method="bca")  # type: ignore[arg-type]
    with pytest.raises(AnalysisError, match="zero variance"):
        welch_t_test([1.0, 1.0], [2.0, 2.0])
    with pytest.raises(AnalysisError, match=r"body rms of passive runs: 1 NaN/inf"):
        compare_controllers([1.0, np.nan, 2.0], [1.0, 2.0], metric="body rms")


@pytest.mark.parametrize("alternative", ["two-sided", "greater", "less"])
def test_paired_permutation_test_matches_scipy(alternative: str) -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(1.0, 0.3, 8)
    b = a - rng.normal(0.1, 0.2, 8)
    ours = paired_permutation_test(a, b, alternative=alternative)  # type: ignore[arg-type]
    ref = stats.permutation_test(
        (a, b),
        lambda x, y, axis: np.mean(x - y, axis=axis),
        permutation_type="samples",
        alternative=alternative,
        n_resamples=np.inf,
    )
    assert ours.exact
    assert ours.n_resamples == 2**8
    assert ours.statistic == pytest.approx(float(np.mean(a - b)))
    assert ours.p_value == pytest.approx(ref.pvalue, rel=1e-12)


def test_paired_permutation_test_refuses_unpaired_samples() -> None:
    with pytest.raises(AnalysisError, match="differ in length"):
        paired_permutation_test([1.0, 2.0], [1.0])
