"""Statistics over runs: spread, bootstrap confidence intervals, tests between controllers.

Beside the paper's one best-matched run per controller (§3.2), every metric and every
improvement rate over all valid runs: :func:`summarize`, :func:`bootstrap_ci`,
:func:`improvement_ci` (the two groups resampled independently), :func:`welch_t_test`,
:func:`permutation_test` (exact or seeded Monte Carlo) and :func:`hedges_g`. Tests and
effect sizes are computed on ``baseline - controller``: for RMS, positive means the
controller is better. Same ``seed``, same numbers. Definitions: ``docs/analysis.md``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import special, stats

from fieldkit.analysis._validate import as_signal
from fieldkit.core.errors import AnalysisError, ParameterError, unknown_name

Alternative = Literal["two-sided", "greater", "less"]
_ALTERNATIVES = ("two-sided", "greater", "less")


def _sample(values: ArrayLike, name: str, min_len: int = 2) -> np.ndarray:
    return as_signal(values, name, min_len=min_len)


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ParameterError(f"confidence must be in (0, 1), got {confidence!r}")


@dataclass(frozen=True)
class ConfidenceInterval:
    """A point estimate and its bootstrap confidence interval (unit of the statistic)."""

    estimate: float
    low: float
    high: float
    confidence: float
    """Confidence level, e.g. 0.95."""
    method: str
    """``"BCa"``, ``"percentile"`` or ``"degenerate"`` (all values equal)."""
    n_resamples: int
    seed: int

    def contains(self, value: float) -> bool:
        """True when ``low <= value <= high``."""
        return self.low <= value <= self.high


@dataclass(frozen=True)
class Summary:
    """Mean, spread and bootstrap CI of the mean of one metric over runs."""

    name: str
    n: int
    mean: float
    std: float
    """Sample standard deviation (ddof = 1)."""
    median: float
    min: float
    max: float
    ci: ConfidenceInterval
    """CI of the mean."""

    def to_dict(self) -> dict[str, float | int | str]:
        """Flat form for tables."""
        return {
            "name": self.name,
            "n": self.n,
            "mean": self.mean,
            "std": self.std,
            "median": self.median,
            "min": self.min,
            "max": self.max,
            "ci_low": self.ci.low,
            "ci_high": self.ci.high,
            "confidence": self.ci.confidence,
        }


def bootstrap_ci(
    values: ArrayLike,
    statistic: Callable[[np.ndarray], float] | None = None,
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
    name: str = "metric",
) -> ConfidenceInterval:
    """Bootstrap CI of ``statistic`` (default: the mean) of one sample.

    Parameters
    ----------
    values
        One value per run (unit of the metric).
    statistic
        Function of a 1-D array returning a float; default :func:`numpy.mean`.
    confidence
        Confidence level.
    n_resamples
        Bootstrap resamples.
    seed
        Seed of :func:`numpy.random.default_rng`.
    method
        ``"BCa"`` (bias-corrected and accelerated) or ``"percentile"``.
    name
        Metric name for error messages.
    """
    _check_confidence(confidence)
    if method not in ("BCa", "percentile"):
        raise unknown_name("bootstrap method", str(method), ["BCa", "percentile"])
    x = _sample(values, name)
    if statistic is None:

        def vec(v: np.ndarray, axis: int = -1) -> np.ndarray:
            return np.asarray(np.mean(v, axis=axis))

    else:
        fn = statistic

        def vec(v: np.ndarray, axis: int = -1) -> np.ndarray:
            return np.apply_along_axis(fn, axis, v)

    est = float(vec(x))
    if np.all(x == x[0]):
        return ConfidenceInterval(est, est, est, confidence, "degenerate", n_resamples, seed)
    res = stats.bootstrap(
        (x,),
        vec,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method=method,
        rng=np.random.default_rng(seed),
        vectorized=True,
    )
    ci = res.confidence_interval
    return ConfidenceInterval(
        est, float(ci.low), float(ci.high), confidence, method, n_resamples, seed
    )


def summarize(
    values: ArrayLike,
    *,
    name: str = "metric",
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
) -> Summary:
    """Mean, sample std, median, range and bootstrap CI of the mean of one metric over runs."""
    x = _sample(values, name)
    ci = bootstrap_ci(
        x, confidence=confidence, n_resamples=n_resamples, seed=seed, method=method, name=name
    )
    return Summary(
        name=name,
        n=int(x.size),
        mean=float(x.mean()),
        std=float(x.std(ddof=1)),
        median=float(np.median(x)),
        min=float(x.min()),
        max=float(x.max()),
        ci=ci,
    )


def improvement_ci(
    passive: ArrayLike,
    active: ArrayLike,
    *,
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: int = 0,
    method: Literal["BCa", "percentile"] = "BCa",
    name: str = "metric",
) -> ConfidenceInterval:
    """Bootstrap CI of the improvement rate of the means [%].

    ``(mean(passive) - mean(active)) / mean(passive) x 100``, positive = the controller is
    better (Tables 4/6's convention); the two groups of runs are resampled independently.
    """
    _check_confidence(confidence)
    p = _sample(passive, f"{name} (baseline runs)")
    a = _sample(active, f"{name} (controller runs)")
    if p.mean() <= 0:
        raise AnalysisError(f"{name}: baseline mean must be > 0 for an improvement rate")

    def stat(pp: np.ndarray, aa: np.ndarray, axis: int = -1) -> np.ndarray:
        mp = np.mean(pp, axis=axis)
        return np.asarray((mp - np.mean(aa, axis=axis)) / mp * 100.0)

    est = float(stat(p, a))
    if np.all(p == p[0]) and np.all(a == a[0]):
        return ConfidenceInterval(est, est, est, confidence, "degenerate", n_resamples, seed)
    res = stats.bootstrap(
        (p, a),
        stat,
        n_resamples=n_resamples,
        confidence_level=confidence,
        method=method,
        rng=np.random.default_rng(seed),
        vectorized=True,
        paired=False,
    )
    ci = res.confidence_interval
    return ConfidenceInterval(
        est, float(ci.low), float(ci.high), confidence, method, n_resamples, seed
    )


@dataclass(frozen=True)
class TestResult:
    """Outcome of a two-sample test on ``baseline - controller``."""

    __test__ = False  # not a pytest test class

    test: str
    statistic: float
    """t for Welch's test; difference of means (unit of the metric) for the permutation test."""
    p_value: float
    alternative: str
    df: float | None = None
    """Welch-Satterthwaite degrees of freedom (t-test only)."""
    n_resamples: int | None = None
    """Relabellings evaluated (permutation test only)."""
    exact: bool | None = None
    """Whether the permutation test enumerated every relabelling."""


def welch_t_test(
    a: ArrayLike, b: ArrayLike, *, alternative: Alternative = "two-sided"
) -> TestResult:
    """Welch's t-test of ``mean(a) - mean(b)`` (unequal variances).

    ``t = (mean_a - mean_b) / sqrt(s_a^2/n_a + s_b^2/n_b)``, df by Welch-Satterthwaite;
    ``alternative="greater"`` tests mean_a > mean_b.
    """
    if alternative not in _ALTERNATIVES:
        raise unknown_name("alternative", str(alternative), list(_ALTERNATIVES))
    x = _sample(a, "sample a")
    y = _sample(b, "sample b")
    va, vb = x.var(ddof=1) / x.size, y.var(ddof=1) / y.size
    se2 = va + vb
    if se2 == 0.0:
        raise AnalysisError("Welch t-test: both samples have zero variance; the test is undefined")
    t = float((x.mean() - y.mean()) / math.sqrt(se2))
    df = float(se2**2 / (va**2 / (x.size - 1) + vb**2 / (y.size - 1)))
    if alternative == "two-sided":
        p = 2.0 * float(stats.t.sf(abs(t), df))
    elif alternative == "greater":
        p = float(stats.t.sf(t, df))
    else:
        p = float(stats.t.cdf(t, df))
    return TestResult("Welch t-test", t, min(p, 1.0), alternative, df=df)


def _permutation_result(
    test: str,
    observed: float,
    null: np.ndarray,
    exact: bool,
    n_resamples: int,
    alternative: str,
) -> TestResult:
    """p-value of ``observed`` against the permutation ``null`` distribution (shared by the
    two permutation tests): exact counts when every relabelling was evaluated, else
    ``(count + 1) / (n_resamples + 1)``; ties within a relative 1e-12 count as "at least as
    extreme"; two-sided p = 2 min(p_less, p_greater), capped at 1."""
    tol = 1e-12 * max(abs(observed), float(np.abs(null).max()), 1e-300)
    n_ge = int(np.count_nonzero(null >= observed - tol))
    n_le = int(np.count_nonzero(null <= observed + tol))
    if exact:
        p_ge, p_le = n_ge / null.size, n_le / null.size
    else:
        p_ge, p_le = (n_ge + 1) / (n_resamples + 1), (n_le + 1) / (n_resamples + 1)
    if alternative == "greater":
        p = p_ge
    elif alternative == "less":
        p = p_le
    else:
        p = min(1.0, 2.0 * min(p_ge, p_le))
    return TestResult(test, observed, p, alternative, n_resamples=int(null.size), exact=exact)


def permutation_test(
    a: ArrayLike,
    b: ArrayLike,
    *,
    n_resamples: int = 9999,
    seed: int = 0,
    alternative: Alternative = "two-sided",
) -> TestResult:
    """Permutation test of the difference of means ``mean(a) - mean(b)``.

    Exact (every relabelling, observed one included) when ``C(n_a + n_b, n_a) <=
    n_resamples``; otherwise ``n_resamples`` seeded random relabellings and
    ``p = (count + 1) / (n_resamples + 1)``. Two-sided p = 2 min(p_less, p_greater), capped at
    1 (as :func:`scipy.stats.permutation_test`). Ties within a relative 1e-12 count as "at
    least as extreme".
    """
    if alternative not in _ALTERNATIVES:
        raise unknown_name("alternative", str(alternative), list(_ALTERNATIVES))
    x = _sample(a, "sample a", 1)
    y = _sample(b, "sample b", 1)
    pooled = np.concatenate([x, y])
    n, na = pooled.size, x.size
    total = pooled.sum()
    observed = float(x.mean() - y.mean())
    n_combos = math.comb(n, na)
    exact = n_combos <= n_resamples
    if exact:
        idx = np.array(list(itertools.combinations(range(n), na)), dtype=np.intp)
        sum_a = pooled[idx].sum(axis=1)
    else:
        rng = np.random.default_rng(seed)
        perms = rng.permuted(np.tile(np.arange(n), (n_resamples, 1)), axis=1)
        sum_a = pooled[perms[:, :na]].sum(axis=1)
    null = sum_a / na - (total - sum_a) / (n - na)
    return _permutation_result(
        "permutation test (difference of means)", observed, null, exact, n_resamples, alternative
    )


def paired_permutation_test(
    a: ArrayLike,
    b: ArrayLike,
    *,
    n_resamples: int = 9999,
    seed: int = 0,
    alternative: Alternative = "two-sided",
) -> TestResult:
    """Sign-flip permutation test of the mean paired difference ``mean(a - b)``.

    For paired samples (``a[i]`` and ``b[i]`` measured on the same road, the same run
    conditions): under the null hypothesis each difference is as likely to have either
    sign. Exact (all ``2**n`` sign patterns, the observed one included) when ``2**n <=
    n_resamples``, otherwise ``n_resamples`` seeded random patterns and ``p = (count + 1) /
    (n_resamples + 1)``; two-sided p = 2 min(p_less, p_greater), capped at 1 (as
    :func:`scipy.stats.permutation_test` with ``permutation_type="samples"``).
    """
    if alternative not in _ALTERNATIVES:
        raise unknown_name("alternative", str(alternative), list(_ALTERNATIVES))
    x = _sample(a, "sample a", 1)
    y = _sample(b, "sample b", 1)
    if x.size != y.size:
        raise AnalysisError(
            f"paired test: the samples differ in length ({x.size} and {y.size}); pair each "
            "value of a with one of b"
        )
    d = x - y
    n = d.size
    observed = float(d.mean())
    exact = 2**n <= n_resamples
    if exact:
        signs = 1.0 - 2.0 * ((np.arange(2**n)[:, None] >> np.arange(n)[None, :]) & 1)
    else:
        rng = np.random.default_rng(seed)
        signs = rng.choice(np.array([-1.0, 1.0]), size=(n_resamples, n))
    null = (signs * d[None, :]).mean(axis=1)
    return _permutation_result(
        "paired sign-flip permutation test (mean difference)",
        observed,
        null,
        exact,
        n_resamples,
        alternative,
    )


def cohens_d(a: ArrayLike, b: ArrayLike) -> float:
    """Cohen's d: ``(mean_a - mean_b) / s_pooled`` with the ddof-1 pooled variance."""
    x = _sample(a, "sample a")
    y = _sample(b, "sample b")
    dof = x.size + y.size - 2
    sp2 = ((x.size - 1) * x.var(ddof=1) + (y.size - 1) * y.var(ddof=1)) / dof
    if sp2 == 0.0:
        raise AnalysisError("effect size: both samples have zero variance")
    return float((x.mean() - y.mean()) / math.sqrt(sp2))


def hedges_g(a: ArrayLike, b: ArrayLike) -> float:
    """Hedges' g: Cohen's d times the exact small-sample correction.

    ``J = Gamma(m/2) / (sqrt(m/2) Gamma((m-1)/2))`` with ``m = n_a + n_b - 2``
    (Hedges 1981); ``J ~ 1 - 3 / (4 m - 1)``.
    """
    x = np.asarray(a, dtype=np.float64)
    y = np.asarray(b, dtype=np.float64)
    m = x.size + y.size - 2
    d = cohens_d(x, y)
    j = math.exp(special.gammaln(m / 2) - special.gammaln((m - 1) / 2)) / math.sqrt(m / 2)
    return d * j


@dataclass(frozen=True)
class ControllerComparison:
    """One metric, one controller against the baseline, over all valid runs."""

    metric: str
    baseline: str
    controller: str
    baseline_summary: Summary
    controller_summary: Summary
    improvement: ConfidenceInterval
    """Improvement rate of the means [%] with its CI (positive = controller better)."""
    welch: TestResult
    """Welch's t-test on baseline - controller."""
    permutation: TestResult
    """Permutation test on baseline - controller."""
    hedges_g: float
    """Effect size of baseline - controller (positive = controller lower)."""
    alpha: float
    """Significance level used for :attr:`significant`."""

    @property
    def significant(self) -> bool:
        """Both tests reject equal means at :attr:`alpha` (two-sided)."""
        return self.welch.p_value < self.alpha and self.permutation.p_value < self.alpha

    def to_pandas(self) -> pd.DataFrame:
        """One row with the means, CIs, improvement, p-values and effect size."""
        b, c = self.baseline_summary, self.controller_summary
        row = {
            "metric": self.metric,
            "baseline": self.baseline,
            "controller": self.controller,
            "n_baseline": b.n,
            "n_controller": c.n,
            "mean_baseline": b.mean,
            "std_baseline": b.std,
            "mean_controller": c.mean,
            "std_controller": c.std,
            "ci_low_controller": c.ci.low,
            "ci_high_controller": c.ci.high,
            "improvement_pct": self.improvement.estimate,
            "improvement_ci_low_pct": self.improvement.low,
            "improvement_ci_high_pct": self.improvement.high,
            "p_welch": self.welch.p_value,
            "p_permutation": self.permutation.p_value,
            "hedges_g": self.hedges_g,
            "significant": self.significant,
        }
        return pd.DataFrame([row])


def compare_controllers(
    baseline_values: ArrayLike,
    controller_values: ArrayLike,
    *,
    metric: str = "metric",
    baseline: str = "passive",
    controller: str = "controller",
    confidence: float = 0.95,
    n_resamples: int = 9999,
    seed: int = 0,
    alpha: float = 0.05,
) -> ControllerComparison:
    """Summaries, improvement CI, Welch and permutation tests and Hedges' g for one metric.

    Parameters
    ----------
    baseline_values, controller_values
        The metric (e.g. body-acceleration RMS [m/s^2]) of each valid run of each controller.
    metric, baseline, controller
        Names for the result and error messages.
    confidence, n_resamples, seed
        Bootstrap settings (the same seed is used for every resampling in this call).
    alpha
        Significance level.
    """
    if not 0.0 < alpha < 1.0:
        raise ParameterError(f"alpha must be in (0, 1), got {alpha!r}")
    p = _sample(baseline_values, f"{metric} of {baseline} runs")
    c = _sample(controller_values, f"{metric} of {controller} runs")
    return ControllerComparison(
        metric=metric,
        baseline=baseline,
        controller=controller,
        baseline_summary=summarize(
            p,
            name=f"{metric} {baseline}",
            confidence=confidence,
            n_resamples=n_resamples,
            seed=seed,
        ),
        controller_summary=summarize(
            c,
            name=f"{metric} {controller}",
            confidence=confidence,
            n_resamples=n_resamples,
            seed=seed,
        ),
        improvement=improvement_ci(
            p, c, name=metric, confidence=confidence, n_resamples=n_resamples, seed=seed
        ),
        welch=welch_t_test(p, c),
        permutation=permutation_test(p, c, n_resamples=n_resamples, seed=seed),
        hedges_g=hedges_g(p, c),
        alpha=alpha,
    )
