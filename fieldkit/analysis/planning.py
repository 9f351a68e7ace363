"""Planning the next trial: runs per controller for a CI half-width and for a power.

From the observed spread of each controller and axis (the RMS of every valid run), two
answers a test engineer needs before booking the next field day:

* :func:`runs_for_half_width`: runs per controller for a ``confidence`` CI of the
  improvement rate no wider than +- H points, by the delta method on the ratio of the
  means with a Welch-Satterthwaite t quantile (:func:`improvement_half_width`);
* :func:`runs_for_power`: runs per controller for a two-sided two-sample t-test at
  ``alpha`` to detect, with probability ``power``, a difference of D points of improvement
  (``delta = D / 100 x baseline mean``), by the noncentral t distribution
  (:func:`two_sample_power`).

:func:`plan_runs` gives both per controller and axis from a per-run metrics frame;
:func:`plan_campaign` from a campaign's runs and selection. Formulas and checks:
``docs/analysis.md``.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import stats

from fieldkit.analysis.field import CONTROLLER_LABELS, FieldSettings, run_metrics
from fieldkit.analysis.selection import SelectionResult
from fieldkit.analysis.tables import BODY_METRICS, MetricSpec
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run

MIN_RUNS_TO_PLAN = 2
"""Fewest valid runs per controller from which a spread (ddof 1) can be estimated."""


@dataclass(frozen=True)
class PlanSettings:
    """Targets of the trial plan (improvement rates in points of %)."""

    half_width_pct: float = 2.0
    """Target half-width of the improvement rate's CI [points of %]."""
    difference_pct: float = 5.0
    """Difference of improvement rate to detect [points of %]."""
    power: float = 0.8
    """Probability of detecting that difference [-]."""
    alpha: float = 0.05
    """Significance level of the two-sided test [-]."""
    confidence: float = 0.95
    """Confidence level of the CI whose half-width is planned [-]."""
    max_runs: int = 10_000
    """Largest number of runs per controller searched; beyond it the answer is inf."""

    def __post_init__(self) -> None:
        for name in ("half_width_pct", "difference_pct"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"PlanSettings.{name} must be > 0 points, got {v!r}")
        for name in ("power", "alpha", "confidence"):
            v = getattr(self, name)
            if not 0.0 < v < 1.0:
                raise ParameterError(f"PlanSettings.{name} must be in (0, 1), got {v!r}")
        if self.max_runs < MIN_RUNS_TO_PLAN:
            raise ParameterError(
                f"PlanSettings.max_runs must be >= {MIN_RUNS_TO_PLAN}, got {self.max_runs}"
            )


def _check_moments(mean_baseline: float, sd_baseline: float, sd_controller: float) -> None:
    if not mean_baseline > 0:
        raise AnalysisError(f"planning: baseline mean must be > 0, got {mean_baseline!r}")
    if not (sd_baseline >= 0 and sd_controller >= 0):
        raise AnalysisError(
            f"planning: standard deviations must be >= 0, got {sd_baseline!r}, {sd_controller!r}"
        )


def improvement_half_width(
    mean_baseline: float,
    sd_baseline: float,
    mean_controller: float,
    sd_controller: float,
    n_baseline: ArrayLike,
    n_controller: ArrayLike | None = None,
    *,
    confidence: float = 0.95,
) -> np.ndarray:
    """Half-width of the ``confidence`` CI of the improvement rate of the means [points].

    ``I = 100 (1 - R)``, ``R = m_c / m_b``; by the delta method ``SE(I) = 100 / m_b
    sqrt(s_c^2 / n_c + R^2 s_b^2 / n_b)``; half-width ``t_q(df) SE(I)`` with ``q = (1 +
    confidence) / 2`` and the Welch-Satterthwaite ``df`` of the two variance terms. Means
    and standard deviations in the metric's unit; ``n_controller`` defaults to
    ``n_baseline`` (equal runs per controller). Vectorised over the run counts.
    """
    _check_moments(mean_baseline, sd_baseline, sd_controller)
    nb = np.asarray(n_baseline, dtype=np.float64)
    nc = nb if n_controller is None else np.asarray(n_controller, dtype=np.float64)
    if np.any(nb < MIN_RUNS_TO_PLAN) or np.any(nc < MIN_RUNS_TO_PLAN):
        raise ParameterError(f"planning: run counts must be >= {MIN_RUNS_TO_PLAN}")
    r = mean_controller / mean_baseline
    u_c = sd_controller**2 / nc
    u_b = r**2 * sd_baseline**2 / nb
    se = 100.0 / mean_baseline * np.sqrt(u_c + u_b)
    denom = u_c**2 / (nc - 1) + u_b**2 / (nb - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        df = np.where(denom > 0, (u_c + u_b) ** 2 / np.where(denom > 0, denom, 1.0), np.inf)
    q = 0.5 + confidence / 2.0
    return np.asarray(stats.t.ppf(q, df) * se, dtype=np.float64)


def _first_n(meets: Callable[[int], bool], max_runs: int) -> float:
    """Smallest n in ``[MIN_RUNS_TO_PLAN, max_runs]`` with ``meets(n)``, for a ``meets``
    that stays true once true (monotone in n), by bisection; ``inf`` when none."""
    lo, hi = MIN_RUNS_TO_PLAN, max_runs
    if meets(lo):
        return float(lo)
    if not meets(hi):
        return math.inf
    while hi - lo > 1:  # meets(hi) and not meets(lo)
        mid = (lo + hi) // 2
        if meets(mid):
            hi = mid
        else:
            lo = mid
    return float(hi)


def runs_for_half_width(
    mean_baseline: float,
    sd_baseline: float,
    mean_controller: float,
    sd_controller: float,
    half_width_pct: float,
    *,
    confidence: float = 0.95,
    max_runs: int = 10_000,
) -> float:
    """Smallest runs per controller (both groups) whose improvement CI half-width is at
    most ``half_width_pct`` points (:func:`improvement_half_width`); ``inf`` beyond
    ``max_runs``. The half-width falls monotonically with n: bisection finds the first n
    that meets the target."""

    def meets(n: int) -> bool:
        hw = improvement_half_width(
            mean_baseline, sd_baseline, mean_controller, sd_controller, n, confidence=confidence
        )
        return bool(hw <= half_width_pct)

    return _first_n(meets, max_runs)


def two_sample_power(effect_size: float, n: ArrayLike, alpha: float = 0.05) -> np.ndarray:
    """Power of the two-sided two-sample t-test with ``n`` runs per group [-].

    ``df = 2 n - 2``, noncentrality ``d sqrt(n / 2)``; power = ``P(T > t_c) + P(T <
    -t_c)`` under the noncentral t, ``t_c`` the ``1 - alpha / 2`` quantile of the central
    t. ``effect_size`` is Cohen's d (difference / pooled standard deviation). Where
    scipy's noncentral t is undefined (noncentrality of tens, power ~ 1) the normal limit
    is used.
    """
    nn = np.asarray(n, dtype=np.float64)
    df = 2.0 * nn - 2.0
    nc = abs(effect_size) * np.sqrt(nn / 2.0)
    tc = stats.t.ppf(1.0 - alpha / 2.0, df)
    power = np.asarray(stats.nct.sf(tc, df, nc) + stats.nct.cdf(-tc, df, nc), dtype=np.float64)
    # far in the tail (noncentrality of tens) scipy's nct gives NaN; the t is then normal
    bad = ~np.isfinite(power)
    if np.any(bad):
        approx = stats.norm.sf(tc - nc) + stats.norm.cdf(-tc - nc)
        power = np.where(bad, approx, power)
    return power


def runs_for_power(
    difference: float,
    sd_baseline: float,
    sd_controller: float,
    *,
    power: float = 0.8,
    alpha: float = 0.05,
    max_runs: int = 10_000,
) -> float:
    """Smallest runs per controller for which the two-sided two-sample t-test at ``alpha``
    detects a mean difference ``difference`` (unit of the metric) with probability
    ``power``; the standard deviation is the pooled ``sqrt((s_b^2 + s_c^2) / 2)``; ``inf``
    beyond ``max_runs``."""
    sd = math.sqrt((sd_baseline**2 + sd_controller**2) / 2.0)
    if sd == 0.0:
        return float(MIN_RUNS_TO_PLAN)
    d = difference / sd
    return _first_n(lambda n: bool(two_sample_power(d, n, alpha) >= power), max_runs)


def plan_runs(
    runs: pd.DataFrame,
    *,
    baseline: str = "passive",
    metrics: Sequence[MetricSpec] = BODY_METRICS,
    settings: PlanSettings | None = None,
    controllers: Sequence[str] | None = None,
    prefix: str = "rms",
) -> pd.DataFrame:
    """Runs per controller needed, per active controller and axis.

    Parameters
    ----------
    runs
        One row per valid run: ``controller`` and ``<prefix>_<metric key>`` (the metric's
        unit), e.g. :attr:`fieldkit.analysis.field.FieldResults.runs`.
    baseline
        Controller the improvement rates refer to.
    metrics
        Axes planned (Table 6's three by default).
    settings
        Targets (default :class:`PlanSettings`).
    controllers
        Active controllers in row order (default: order of first appearance).
    prefix
        Metric column prefix.

    Returns
    -------
    pandas.DataFrame
        One row per controller and metric: the inputs (``n_*``, ``mean_*``, ``sd_*`` in
        ``unit``, ``improvement_pct``), the CI half-width and power with today's runs, and
        ``runs_for_half_width`` / ``runs_for_power`` (runs per controller; inf beyond
        ``max_runs``) with their targets.

    Raises
    ------
    AnalysisError
        A controller (the baseline included) has fewer than :data:`MIN_RUNS_TO_PLAN` runs,
        or a metric column is missing.
    """
    s = settings or PlanSettings()
    if "controller" not in runs.columns:
        raise AnalysisError("planning: the runs frame has no 'controller' column")
    for m in metrics:
        if f"{prefix}_{m.key}" not in runs.columns:
            raise AnalysisError(f"planning: the runs frame has no column {prefix}_{m.key!r}")
    names = list(dict.fromkeys(str(c) for c in runs["controller"]))
    actives = [c for c in (controllers or names) if c != baseline]
    counts = runs.groupby("controller").size()
    short = {c: int(counts.get(c, 0)) for c in [baseline, *actives]}
    few = {c: n for c, n in short.items() if n < MIN_RUNS_TO_PLAN}
    if few:
        listed = ", ".join(f"{c}: {n}" for c, n in few.items())
        raise AnalysisError(
            f"planning needs at least {MIN_RUNS_TO_PLAN} valid runs per controller to "
            f"estimate the spread; valid runs {listed}"
        )
    if not actives:
        raise AnalysisError(f"planning: no controller besides the baseline {baseline!r}")
    base = runs[runs["controller"] == baseline]
    rows: list[dict[str, object]] = []
    for c in actives:
        mine = runs[runs["controller"] == c]
        for m in metrics:
            xb = base[f"{prefix}_{m.key}"].to_numpy(dtype=np.float64)
            xc = mine[f"{prefix}_{m.key}"].to_numpy(dtype=np.float64)
            mb, sb, mc, sc = xb.mean(), xb.std(ddof=1), xc.mean(), xc.std(ddof=1)
            delta = s.difference_pct / 100.0 * mb
            sd_pooled = math.sqrt((sb**2 + sc**2) / 2.0)
            n_now = min(xb.size, xc.size)
            rows.append(
                {
                    "controller": c,
                    "metric": m.key,
                    "unit": m.unit,
                    "n_baseline": int(xb.size),
                    "n_controller": int(xc.size),
                    "mean_baseline": float(mb),
                    "sd_baseline": float(sb),
                    "mean_controller": float(mc),
                    "sd_controller": float(sc),
                    "improvement_pct": float((mb - mc) / mb * 100.0),
                    "half_width_now_pct": float(
                        improvement_half_width(
                            mb, sb, mc, sc, xb.size, xc.size, confidence=s.confidence
                        )
                    ),
                    "half_width_target_pct": s.half_width_pct,
                    "runs_for_half_width": runs_for_half_width(
                        mb,
                        sb,
                        mc,
                        sc,
                        s.half_width_pct,
                        confidence=s.confidence,
                        max_runs=s.max_runs,
                    ),
                    "difference_pct": s.difference_pct,
                    "difference": float(delta),
                    "power_now": float(two_sample_power(delta / sd_pooled, n_now, s.alpha))
                    if sd_pooled > 0
                    else 1.0,
                    "power_target": s.power,
                    "runs_for_power": runs_for_power(
                        delta, sb, sc, power=s.power, alpha=s.alpha, max_runs=s.max_runs
                    ),
                    "alpha": s.alpha,
                    "confidence": s.confidence,
                    "max_runs": s.max_runs,
                }
            )
    return pd.DataFrame(rows)


def plan_campaign(
    runs: Iterable[Run],
    selection: SelectionResult,
    *,
    settings: PlanSettings | None = None,
    field_settings: FieldSettings | None = None,
) -> pd.DataFrame:
    """:func:`plan_runs` over the valid runs of a campaign (the selection's candidates),
    each run's RMS computed as the field results compute it (:func:`run_metrics`)."""
    fs = field_settings or FieldSettings()
    valid = set(selection.candidates)
    records = [run_metrics(r, fs) for r in runs if r.meta.run_id in valid]
    frame = pd.DataFrame(records, columns=None if records else ["controller"])
    # the paper's order (CONTROLLER_LABELS), then any other controller by name
    present = {str(c) for c in frame.get("controller", [])} | set(selection.selected)
    order = [c for c in CONTROLLER_LABELS if c in present and c != fs.baseline]
    extra = sorted(present - {fs.baseline, *order})
    return plan_runs(
        frame,
        baseline=fs.baseline,
        metrics=fs.metrics,
        settings=settings,
        controllers=[*order, *extra],
    )


def _runs_text(n: float, max_runs: int) -> str:
    return str(int(n)) if math.isfinite(n) else f"> {max_runs}"


def format_plan(
    plan: pd.DataFrame,
    *,
    labels: Mapping[str, str] | None = None,
    metric_labels: Mapping[str, str] | None = None,
) -> str:
    """The plan as an aligned text table: controller, axis, n now, improvement, CI
    half-width now, runs for the half-width target, power now, runs for the power target."""
    if plan.empty:
        return "no controller to plan"
    lab = labels or {}
    mlab = metric_labels or {}
    r0 = plan.iloc[0]
    head = [
        "controller",
        "axis",
        "n now",
        "improvement [%]",
        "CI +- now [pts]",
        f"runs for +-{r0.half_width_target_pct:g} pts",
        "power now",
        f"runs for {r0.power_target:.0%} power at {r0.difference_pct:g} pts",
    ]
    records = [{str(k): v for k, v in rec.items()} for rec in plan.to_dict("records")]
    body = [
        [
            lab.get(str(r["controller"]), str(r["controller"])),
            mlab.get(str(r["metric"]), str(r["metric"])),
            f"{r['n_baseline']} + {r['n_controller']}",
            f"{r['improvement_pct']:.1f}",
            f"{r['half_width_now_pct']:.1f}",
            _runs_text(float(r["runs_for_half_width"]), int(r["max_runs"])),
            f"{r['power_now']:.2f}",
            _runs_text(float(r["runs_for_power"]), int(r["max_runs"])),
        ]
        for r in records
    ]
    widths = [max(len(row[i]) for row in [head, *body]) for i in range(len(head))]

    def line(cells: list[str]) -> str:
        left = cells[:2]
        right = cells[2:]
        return "  ".join(
            [*(c.ljust(w) for c, w in zip(left, widths[:2], strict=True))]
            + [c.rjust(w) for c, w in zip(right, widths[2:], strict=True)]
        ).rstrip()

    rule = "  ".join("-" * w for w in widths)
    conf = float(r0.confidence)
    foot = (
        f"runs per controller; CI: {conf:.0%} CI of the improvement rate (delta method, t "
        f"quantile); power: two-sided two-sample t-test at alpha = {r0.alpha:g} for a "
        f"difference of {r0.difference_pct:g} points of improvement"
    )
    return "\n".join([line(head), rule, *(line(b) for b in body), *textwrap.wrap(foot, 100)])
