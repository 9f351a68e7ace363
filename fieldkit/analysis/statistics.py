"""Statistics over runs: spread, bootstrap confidence intervals, tests between controllers.

Beside the paper's one best-matched run per controller (§3.2), every metric and every
improvement rate over all valid runs: :func:`summarize`, :func:`bootstrap_ci`,
:func:`improvement_ci` (the two groups resampled independently), :func:`welch_t_test`,
:func:`permutation_test` (exact or seeded Monte Carlo), its resolution
:func:`permutation_resolution`, and :func:`hedges_g` with :func:`hedges_g_ci`. The
permutation test decides significance (:data:`DECIDING_TEST`); Welch's t-test is shown
beside it. A bootstrap CI from fewer than :data:`MIN_RUNS_RELIABLE_CI` runs per group is
marked indicative. Tests and effect sizes are computed on ``baseline - controller``: for
RMS, positive means the controller is better. Same ``seed``, same numbers. Definitions:
``docs/analysis.md``.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import optimize, special, stats

from fieldkit.analysis._validate import as_signal
from fieldkit.core.errors import AnalysisError, ParameterError, unknown_name

Alternative = Literal["two-sided", "greater", "less"]
_ALTERNATIVES = ("two-sided", "greater", "less")

DECIDING_TEST = "permutation"
"""Short name of the test whose p decides significance in every table and sentence."""

MIN_RUNS_RELIABLE_CI = 10
"""Fewest runs per group for which a bootstrap CI is stated as a CI; below it the CI is
marked indicative. With n runs the bootstrap spread of a mean is the ddof-0 standard error,
so a nominal 95 % interval covers about ``P(|t_{n-1}| < 1.96 sqrt((n - 1) / n))`` for
normal data (:func:`bootstrap_coverage_normal`): 0.60 at n = 2, 0.85 at n = 5, 0.898 at
n = 9, 0.904 at n = 10; 10 is the first n at which it reaches 0.90 (``docs/analysis.md``)."""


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
    """``"BCa"``, ``"percentile"`` (asked for, or where BCa's bias or acceleration is
    undefined), ``"degenerate"`` (all values equal) or ``"noncentral t"`` (:func:`hedges_g_ci`)."""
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


def bootstrap_coverage_normal(n: int, confidence: float = 0.95) -> float:
    """Approximate coverage of a nominal ``confidence`` bootstrap CI of a mean of ``n``
    normal values [-].

    The bootstrap distribution of the mean has the ddof-0 standard error ``s sqrt((n-1)/n)
    / sqrt(n)`` and (near) normal quantiles, so the interval is ``mean +- z s sqrt((n-1)/n)
    / sqrt(n)``, whose coverage is ``P(|t_{n-1}| < z sqrt((n - 1) / n))``. Defines
    :data:`MIN_RUNS_RELIABLE_CI`.
    """
    _check_confidence(confidence)
    if n < 2:
        raise ParameterError(f"bootstrap coverage needs n >= 2 runs, got {n}")
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    return float(1.0 - 2.0 * stats.t.sf(z * math.sqrt((n - 1) / n), n - 1))


def _bootstrap(
    data: tuple[np.ndarray, ...],
    stat: Callable[..., np.ndarray],
    *,
    method: str,
    confidence: float,
    n_resamples: int,
    seed: int,
) -> tuple[float, float, str]:
    """``scipy.stats.bootstrap`` CI (low, high, method): BCa falls back to the percentile
    interval when its bias or acceleration is undefined (a non-finite bound)."""
    for meth in (method, "percentile") if method == "BCa" else (method,):
        with warnings.catch_warnings():
            # an undefined BCa shows as a non-finite bound, handled below
            warnings.simplefilter("ignore", stats.DegenerateDataWarning)
            warnings.simplefilter("ignore", RuntimeWarning)
            res = stats.bootstrap(
                data,
                stat,
                n_resamples=n_resamples,
                confidence_level=confidence,
                method=meth,
                rng=np.random.default_rng(seed),
                vectorized=True,
                paired=False,
            )
        lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
        if math.isfinite(lo) and math.isfinite(hi):
            return lo, hi, meth
    return lo, hi, method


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
    lo, hi, used = _bootstrap(
        (x,), vec, method=method, confidence=confidence, n_resamples=n_resamples, seed=seed
    )
    return ConfidenceInterval(est, lo, hi, confidence, used, n_resamples, seed)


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
    lo, hi, used = _bootstrap(
        (p, a), stat, method=method, confidence=confidence, n_resamples=n_resamples, seed=seed
    )
    return ConfidenceInterval(est, lo, hi, confidence, used, n_resamples, seed)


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


def permutation_resolution(
    n_a: int,
    n_b: int,
    n_resamples: int = 9999,
    alternative: Alternative = "two-sided",
) -> float:
    """The smallest p :func:`permutation_test` can return for groups of ``n_a`` and ``n_b``
    runs [-] (its resolution).

    Exact (``C(n_a + n_b, n_a) <= n_resamples``): the most extreme relabelling is the only
    one as extreme as itself when the values are distinct, so one-sided ``1 / C(n_a + n_b,
    n_a)``; Monte Carlo: ``1 / (n_resamples + 1)``. Two-sided doubles it (the test's ``2
    min(p_less, p_greater)``), capped at 1. Tied values can only raise the smallest p. When
    it is at least alpha no outcome can be significant: 2 + 2 runs give 2 / 6 = 0.33.
    """
    if alternative not in _ALTERNATIVES:
        raise unknown_name("alternative", str(alternative), list(_ALTERNATIVES))
    if n_a < 1 or n_b < 1:
        raise ParameterError(f"permutation resolution needs >= 1 run per group, got {n_a}, {n_b}")
    if n_resamples < 1:
        raise ParameterError(f"n_resamples must be >= 1, got {n_resamples}")
    n_combos = math.comb(n_a + n_b, n_a)
    one_sided = 1.0 / n_combos if n_combos <= n_resamples else 1.0 / (n_resamples + 1)
    return min(1.0, 2.0 * one_sided) if alternative == "two-sided" else one_sided


def format_p(p: float) -> str:
    """A p-value as shown: ``"< 0.001"`` below 0.001, else two significant digits
    (``"= 0.013"``, ``"= 0.33"``, ``"= 1"``)."""
    if not math.isfinite(p):
        return "= n/a"
    if p < 0.001:
        return "< 0.001"
    return f"= {p:.2g}"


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


def hedges_g_ci(a: ArrayLike, b: ArrayLike, *, confidence: float = 0.95) -> ConfidenceInterval:
    """Hedges' g of ``a - b`` with its CI by inverting the noncentral t distribution.

    With equal variances ``t = d sqrt(n_a n_b / (n_a + n_b))`` follows a noncentral t with
    ``n_a + n_b - 2`` degrees of freedom and noncentrality ``delta sqrt(n_a n_b / (n_a +
    n_b))``; the bounds are the noncentralities at which the observed t sits at the upper
    and lower ``(1 - confidence) / 2`` quantiles (Steiger & Fouladi 1997), scaled back to d
    and multiplied by Hedges' J as the estimate is. Method ``"noncentral t"``.
    """
    _check_confidence(confidence)
    x = _sample(a, "sample a")
    y = _sample(b, "sample b")
    d = cohens_d(x, y)
    g = hedges_g(x, y)
    j = g / d if d != 0.0 else 1.0
    scale = math.sqrt(x.size * y.size / (x.size + y.size))
    df = x.size + y.size - 2
    t_obs = d * scale
    tail = (1.0 - confidence) / 2.0

    def bound(q: float) -> float:
        # nct.cdf(t_obs, df, nc) falls monotonically with nc: bracket, then solve. The
        # bracket grows in steps of ~1 (the noncentral t's spread), so nct stays in the
        # range where scipy evaluates it (far tails give NaN).
        def f(nc: float) -> float:
            return float(stats.nct.cdf(t_obs, df, nc)) - q

        step = 2.0 + abs(t_obs) / max(df, 1) ** 0.5
        lo, hi = t_obs - step, t_obs + step
        for _ in range(1000):  # bounded: NaN or a flat tail ends in the fallback below
            if not f(lo) < 0.0:
                break
            lo -= step
        for _ in range(1000):
            if not f(hi) > 0.0:
                break
            hi += step
        return float(optimize.brentq(f, lo, hi, xtol=1e-10))

    try:
        with np.errstate(all="ignore"):
            nc_low, nc_high = bound(1.0 - tail), bound(tail)
        if not (math.isfinite(nc_low) and math.isfinite(nc_high)):
            raise ValueError("non-finite bound")
    except (ValueError, RuntimeError):
        # far in the tails scipy's noncentral t gives NaN (few runs, a huge effect): the
        # large-sample standard error of g (Hedges & Olkin 1985, eq. 5.15) instead
        n = x.size + y.size
        se = math.sqrt(n / (x.size * y.size) + g * g / (2.0 * n))
        z = float(stats.norm.ppf(1.0 - tail))
        return ConfidenceInterval(
            g, g - z * se, g + z * se, confidence, "normal approximation", 0, 0
        )
    return ConfidenceInterval(
        g, nc_low / scale * j, nc_high / scale * j, confidence, "noncentral t", 0, 0
    )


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
    """Significance level of the deciding (permutation) test."""
    hedges_g_ci: ConfidenceInterval | None = None
    """Hedges' g with its noncentral-t CI (:func:`hedges_g_ci`); None when undefined."""

    @property
    def test(self) -> str:
        """Name of the test that decides significance (:data:`DECIDING_TEST`)."""
        return DECIDING_TEST

    @property
    def p_value(self) -> float:
        """p of the deciding test (two-sided permutation test) [-]."""
        return self.permutation.p_value

    @property
    def p_min(self) -> float:
        """Smallest p the permutation test can return with these n [-]
        (:func:`permutation_resolution`)."""
        n = self.permutation.n_resamples or 1
        return permutation_resolution(
            self.baseline_summary.n, self.controller_summary.n, n, "two-sided"
        )

    @property
    def can_reach_significance(self) -> bool:
        """Whether any outcome could be significant at :attr:`alpha` with these n."""
        return self.p_min < self.alpha

    @property
    def decision(self) -> str:
        """``"significant"``, ``"not significant"`` (permutation p against alpha) or ``"n
        too small"`` (even the most extreme outcome could not reach alpha)."""
        if not self.can_reach_significance:
            return "n too small"
        return "significant" if self.p_value < self.alpha else "not significant"

    @property
    def significant(self) -> bool:
        """The permutation test rejects equal means at :attr:`alpha` (two-sided)."""
        return self.decision == "significant"

    @property
    def p_text(self) -> str:
        """The deciding p with its test's name, and the resolution when it bars
        significance: ``"permutation p < 0.001"``, ``"permutation p = 0.33 (smallest
        attainable 0.33 with 2 + 2 runs)"``."""
        text = f"{DECIDING_TEST} p {format_p(self.p_value)}"
        if not self.can_reach_significance:
            nb, nc = self.baseline_summary.n, self.controller_summary.n
            text += f" (smallest attainable {self.p_min:.2g} with {nb} + {nc} runs)"
        return text

    @property
    def ci_reliable(self) -> bool:
        """Whether both groups have at least :data:`MIN_RUNS_RELIABLE_CI` runs (else the
        bootstrap CI of the improvement is indicative only)."""
        return min(self.baseline_summary.n, self.controller_summary.n) >= MIN_RUNS_RELIABLE_CI

    @property
    def ci_method(self) -> str:
        """How the improvement CI was computed: ``"bootstrap BCa"``, ``"bootstrap
        percentile"`` or ``"degenerate"``; ``", indicative"`` appended below
        :data:`MIN_RUNS_RELIABLE_CI` runs per group."""
        m = self.improvement.method
        text = m if m == "degenerate" else f"bootstrap {m}"
        return text if self.ci_reliable else f"{text}, indicative"

    def to_pandas(self) -> pd.DataFrame:
        """One row with the means, CIs, improvement, p-values, the deciding test, its
        resolution and decision, and the effect size with its CI."""
        b, c = self.baseline_summary, self.controller_summary
        g = self.hedges_g_ci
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
            "test": self.test,
            "p": self.p_value,
            "p_min": self.p_min,
            "ci_method": self.ci_method,
            "decision": self.decision,
            "hedges_g_ci_low": g.low if g is not None else math.nan,
            "hedges_g_ci_high": g.high if g is not None else math.nan,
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
    """Summaries, improvement CI, the permutation test (deciding) and Welch's t-test, and
    Hedges' g with its CI for one metric.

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
        hedges_g_ci=hedges_g_ci(p, c, confidence=confidence),
    )
