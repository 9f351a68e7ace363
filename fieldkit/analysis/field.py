"""Field results: Table 6 from the best-matched runs, and statistics over all valid runs.

:func:`analyse_field` gives Table 6 (§3.2: RMS of body [m/s^2], pitch and roll [rad/s^2]
acceleration of each controller's best-matched run, :mod:`fieldkit.analysis.selection`,
and the improvement against passive), the all-runs statistics with bootstrap CIs and
tests (:mod:`fieldkit.analysis.statistics`) and ISO 2631-1 per run and controller (Wk on
body, We on pitch and roll; :mod:`fieldkit.analysis.comfort`). Non-finite samples are
dropped and counted in ``n_dropped``. See ``docs/analysis.md``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from fieldkit.analysis.comfort import comfort
from fieldkit.analysis.metrics import improvement_rate, rms
from fieldkit.analysis.selection import SelectionResult
from fieldkit.analysis.statistics import (
    MIN_RUNS_RELIABLE_CI,
    ControllerComparison,
    compare_controllers,
    format_p,
    summarize,
)
from fieldkit.analysis.tables import BODY_METRICS, ComparisonTable, MetricSpec
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run

CONTROLLER_LABELS: Mapping[str, str] = {
    "passive": "Passive suspension",
    "bp-ts": "BP&T-S",
    "afsa-bp-ts": "AFSA-BP&T-S",
}
"""Display names of the paper's three controllers (Table 6's spelling)."""

COMFORT_WEIGHTINGS: Mapping[str, str] = {"body_acc": "Wk", "pitch_acc": "We", "roll_acc": "We"}
"""ISO 2631-1 weighting of each channel: Wk vertical, We rotational."""

AXIS_NAMES: Mapping[str, str] = {
    "body_acc": "sprung-mass",
    "pitch_acc": "pitch",
    "roll_acc": "roll",
}
"""Short axis names of the verdict lines (with the statistic: "sprung-mass RMS")."""


def axis_label(metric: MetricSpec) -> str:
    """Short name of a metric in a verdict line: ``"sprung-mass RMS"``, ``"pitch RMS"``."""
    return f"{AXIS_NAMES.get(metric.key, metric.label.lower())} {metric.statistic}"


def _range_text(low: float, high: float) -> str:
    """``"62.0–63.7"``; ``"-1.0 to 7.5"`` when a bound is negative (no dash beside a minus)."""
    return f"{low:.1f}–{high:.1f}" if low >= 0 else f"{low:.1f} to {high:.1f}"


@dataclass(frozen=True)
class Verdict:
    """One controller's answer on one axis over all valid runs, with its statistics.

    Rates in points of % (positive = the controller lowers the metric); ``p`` of the
    deciding test (``test``), ``p_min`` its smallest attainable value with these n.
    """

    controller: str
    metric: str
    """Metric key, e.g. ``"body_acc"``."""
    label: str
    """Axis as said in the text, e.g. ``"sprung-mass RMS"``."""
    improvement_pct: float
    ci_low_pct: float
    ci_high_pct: float
    ci_method: str
    """E.g. ``"bootstrap BCa"``; ``", indicative"`` appended for too few runs."""
    n_baseline: int
    n_controller: int
    test: str
    p: float
    p_min: float
    decision: str
    """``"significant"``, ``"not significant"`` or ``"n too small"``."""
    best_matched_pct: float
    """Improvement of the best-matched run (Table 6, the paper's method) [%]."""
    text: str
    """The verdict line."""
    confidence: float = 0.95
    ci_reliable: bool = True
    """False below :data:`~fieldkit.analysis.statistics.MIN_RUNS_RELIABLE_CI` runs per group."""


@dataclass(frozen=True)
class FieldSettings:
    """How the field results are computed."""

    baseline: str = "passive"
    """Controller the improvements refer to."""
    metrics: tuple[MetricSpec, ...] = BODY_METRICS
    """Channels evaluated (Table 6's three)."""
    window_s: tuple[float, float] | None = None
    """Time window of each run [s] (half-open); None: the whole run."""
    confidence: float = 0.95
    """Confidence level of the bootstrap CIs."""
    n_resamples: int = 9999
    """Bootstrap and permutation resamples."""
    alpha: float = 0.05
    """Significance level of the tests."""
    seed: int = 0
    """Seed of every resampling."""
    comfort_method: str = "iir"
    """ISO 2631-1 weighting by the causal filter (``"iir"``) or in frequency (``"fft"``)."""

    def __post_init__(self) -> None:
        if self.n_resamples < 99:
            raise ParameterError(f"FieldSettings.n_resamples must be >= 99, got {self.n_resamples}")


def _finite(x: np.ndarray) -> tuple[np.ndarray, int]:
    keep = np.isfinite(x)
    return x[keep], int(x.size - keep.sum())


def run_metrics(run: Run, settings: FieldSettings) -> dict[str, float | int | str]:
    """RMS and ISO 2631-1 values of one run, one flat record.

    Per metric channel ``<ch>``: ``rms_<ch>``, ``rms_w_<ch>`` (weighted RMS) and ``mtvv_<ch>``
    in the channel's unit (``MetricSpec.unit``: m/s^2 or rad/s^2), ``vdv_<ch>`` in that unit
    times s^0.25, ``crest_<ch>`` (dimensionless); ``n_dropped``, the most non-finite samples
    left out of one channel.
    """
    rec: dict[str, float | int | str] = {
        "run_id": run.meta.run_id,
        "controller": run.meta.controller,
        "run_index": run.meta.run_index,
    }
    t = run.data["t"].to_numpy(dtype=np.float64)
    keep = np.ones(t.size, bool)
    if settings.window_s is not None:
        keep = (t >= settings.window_s[0]) & (t < settings.window_s[1])
    fs = run.fs_hz
    dropped = 0
    for m in settings.metrics:
        x, n_bad = _finite(run.channel(m.key).to_numpy(dtype=np.float64)[keep])
        dropped = max(dropped, n_bad)
        name = f"run {run.meta.run_id!r} {m.key}"
        if x.size < 2:
            raise AnalysisError(f"{name}: fewer than two finite samples in the window")
        rec[f"rms_{m.key}"] = rms(x, name=name)
        c = comfort(
            x,
            fs,
            COMFORT_WEIGHTINGS.get(m.key, "Wk"),
            method="fft" if settings.comfort_method == "fft" else "iir",
            channel=m.key,
            unit=m.unit,
        )
        rec[f"rms_w_{m.key}"] = c.rms_weighted
        rec[f"vdv_{m.key}"] = c.vdv
        rec[f"mtvv_{m.key}"] = c.mtvv
        rec[f"crest_{m.key}"] = c.crest_factor
    rec["n_dropped"] = dropped
    return rec


@dataclass(frozen=True, eq=False)
class FieldResults:
    """Table 6, the all-runs statistics and the ISO 2631-1 values of a campaign."""

    settings: FieldSettings
    selected: Mapping[str, str]
    """Controller -> best-matched run id."""
    controllers: tuple[str, ...]
    """Controllers in table order, baseline first."""
    runs: pd.DataFrame
    """Per valid run: ``rms_<ch>``, ``rms_w_<ch>``, ``vdv_<ch>``, ``mtvv_<ch>``,
    ``crest_<ch>``, ``selected`` (bool)."""
    summaries: pd.DataFrame
    """Per controller and metric: n, mean, std, median, min, max, CI of the mean."""
    comparisons: tuple[ControllerComparison, ...]
    """Each active controller against the baseline, then the active controllers pairwise."""

    def label(self, ctrl: str) -> str:
        """Display name of a controller."""
        return CONTROLLER_LABELS.get(ctrl, ctrl)

    def best_values(self, prefix: str = "rms") -> dict[str, dict[str, float]]:
        """Controller -> channel -> value of the best-matched run (``prefix`` ``rms``,
        ``rms_w``, ``vdv``, ``mtvv``, ``crest``)."""
        by_id = self.runs.set_index("run_id")
        out: dict[str, dict[str, float]] = {}
        for c in self.controllers:
            row = {str(k): v for k, v in by_id.loc[self.selected[c]].to_dict().items()}
            out[c] = {m.key: float(row[f"{prefix}_{m.key}"]) for m in self.settings.metrics}
        return out

    def mean_values(self, prefix: str = "rms") -> dict[str, dict[str, float]]:
        """Controller -> channel -> mean over the valid runs."""
        g = self.runs.groupby("controller")
        return {
            c: {
                m.key: float(g.get_group(c)[f"{prefix}_{m.key}"].mean())
                for m in self.settings.metrics
            }
            for c in self.controllers
        }

    def table6(self) -> ComparisonTable:
        """Table 6: RMS of the best-matched runs and improvement against the baseline."""
        return ComparisonTable.build(
            "table6",
            "Table 6 - field test, best-matched run per controller",
            self.best_values(),
            metrics=self.settings.metrics,
            baseline=self.settings.baseline,
            paper="table6",
            rows=self.controllers,
            row_labels={c: self.label(c) for c in self.controllers},
            caption="RMS of one run per controller chosen by the §3.2 selection",
        )

    def all_runs_table(self) -> ComparisonTable:
        """Table 6's layout with the means over all valid runs (improvement of the means)."""
        n = self.runs.groupby("controller").size()
        counts = ", ".join(f"{self.label(c)} n = {int(n[c])}" for c in self.controllers)
        return ComparisonTable.build(
            "table6_all_runs",
            "Table 6, all valid runs - mean RMS per controller",
            self.mean_values(),
            metrics=self.settings.metrics,
            baseline=self.settings.baseline,
            paper="table6",
            rows=self.controllers,
            row_labels={c: self.label(c) for c in self.controllers},
            caption=f"mean over the runs that passed the selection's gates ({counts})",
        )

    def statistics(self) -> pd.DataFrame:
        """One row per comparison and metric: means, CIs, improvement [%] with CI, p-values
        (Welch, permutation), Hedges' g with its CI, and the deciding test: ``test``, its
        ``p``, ``p_min`` (smallest attainable), ``ci_method`` and ``decision``
        (``significant`` = ``decision == "significant"``)."""
        frames = [c.to_pandas() for c in self.comparisons]
        if not frames:
            return pd.DataFrame()
        return pd.concat(frames, ignore_index=True)

    def comfort_table(self) -> pd.DataFrame:
        """ISO 2631-1 per controller and channel: weighting, best run's a_w, VDV, MTVV and
        crest factor, and mean +- std of a_w and VDV over the valid runs."""
        best = {p: self.best_values(p) for p in ("rms_w", "vdv", "mtvv", "crest")}
        rows: list[dict[str, object]] = []
        for c in self.controllers:
            mine = self.runs[self.runs["controller"] == c]
            rows.extend(
                {
                    "controller": c,
                    "channel": m.key,
                    "weighting": COMFORT_WEIGHTINGS.get(m.key, "Wk"),
                    "unit": m.unit,
                    "best_rms_w": best["rms_w"][c][m.key],
                    "best_vdv": best["vdv"][c][m.key],
                    "best_mtvv": best["mtvv"][c][m.key],
                    "best_crest_factor": best["crest"][c][m.key],
                    "mean_rms_w": float(mine[f"rms_w_{m.key}"].mean()),
                    "std_rms_w": float(mine[f"rms_w_{m.key}"].std(ddof=1))
                    if len(mine) > 1
                    else math.nan,
                    "mean_vdv": float(mine[f"vdv_{m.key}"].mean()),
                    "n_runs": len(mine),
                }
                for m in self.settings.metrics
            )
        df = pd.DataFrame(rows)
        df.attrs["units"] = {"best_vdv": "unit*s^0.25", "mean_vdv": "unit*s^0.25"}
        return df

    def comparison(
        self, controller: str, metric: str, baseline: str | None = None
    ) -> ControllerComparison:
        """The comparison of ``controller`` against ``baseline`` (default passive) for one
        metric key."""
        base = baseline or self.settings.baseline
        for c in self.comparisons:
            if c.controller == controller and c.baseline == base and c.metric == metric:
                return c
        raise AnalysisError(
            f"no comparison of {controller!r} against {base!r} for {metric!r}; "
            f"controllers: {list(self.controllers)}"
        )

    def verdicts(self) -> list[Verdict]:
        """Per active controller and metric (against the baseline), the answer over all
        valid runs: improvement with its CI and method, n, the deciding test's p, its
        resolution and the decision, and the best-matched run's improvement beside it."""
        best = self.table6()
        base = self.settings.baseline
        out: list[Verdict] = []
        for c in self.controllers:
            if c == base:
                continue
            for m in self.settings.metrics:
                try:
                    cmp = self.comparison(c, m.key)
                except AnalysisError:
                    continue
                out.append(_verdict(self.label(c), cmp, m, best.improvement_pct[c][m.key]))
        return out

    def headline(self) -> list[str]:
        """The answer first: per active controller, the mean improvement of each metric over
        all valid runs with its CI, the deciding test's p and decision, and the best-matched
        run's figure."""
        out = []
        by_ctrl: dict[str, list[Verdict]] = {}
        for v in self.verdicts():
            by_ctrl.setdefault(v.controller, []).append(v)
        specs = {m.key: m for m in self.settings.metrics}
        for c, vs in by_ctrl.items():
            parts = []
            for v in vs:
                ci = f"{v.confidence:.0%} CI {v.ci_low_pct:.1f} to {v.ci_high_pct:.1f} %"
                if not v.ci_reliable:
                    ci += ", indicative"
                parts.append(
                    f"{specs[v.metric].label.lower()} {v.improvement_pct:.1f} % ({ci}, "
                    f"{v.test} p {format_p(v.p)}, {v.decision}; best-matched run "
                    f"{v.best_matched_pct:.1f} %)"
                )
            n = vs[0].n_controller
            out.append(
                f"{self.label(c)} against {self.label(self.settings.baseline)}, mean RMS "
                f"improvement over {n} valid runs: " + "; ".join(parts) + "."
            )
        return out

    def to_pandas(self) -> pd.DataFrame:
        """Table 6 as a DataFrame (see :meth:`ComparisonTable.to_pandas`)."""
        return self.table6().to_pandas()


def _verdict(name: str, cmp: ControllerComparison, m: MetricSpec, best_pct: float) -> Verdict:
    """One :class:`Verdict` and its line, e.g. "AFSA-BP&T-S lowers sprung-mass RMS by
    62.8 % (95 % CI 62.0–63.7, n = 19 + 19, permutation p < 0.001, significant);
    best-matched run 61.7 %". "raises" (and the CI of the rise) when the rate is negative."""
    ci = cmp.improvement
    nb, nc = cmp.baseline_summary.n, cmp.controller_summary.n
    est, lo, hi = ci.estimate, ci.low, ci.high
    verb = "lowers" if est >= 0 else "raises"
    if est < 0:
        est, lo, hi = -est, -hi, -lo
    label = axis_label(m)
    ci_text = f"{ci.confidence * 100:.0f} % CI {_range_text(lo, hi)}"
    if not cmp.ci_reliable:
        ci_text = f"indicative {ci_text} from fewer than {MIN_RUNS_RELIABLE_CI} runs per group"
    p_text = f"{cmp.test} p {format_p(cmp.p_value)}"
    if cmp.decision == "n too small":
        p_text += (
            f": n too small to reach significance (smallest attainable {cmp.test} p = "
            f"{cmp.p_min:.2g} with {nb} + {nc} runs)"
        )
    else:
        p_text += f", {cmp.decision}"
    text = (
        f"{name} {verb} {label} by {est:.1f} % ({ci_text}, n = {nb} + {nc}, {p_text}); "
        f"best-matched run {best_pct:.1f} %"
    )
    return Verdict(
        controller=cmp.controller,
        metric=m.key,
        label=label,
        improvement_pct=ci.estimate,
        ci_low_pct=ci.low,
        ci_high_pct=ci.high,
        ci_method=cmp.ci_method,
        n_baseline=nb,
        n_controller=nc,
        test=cmp.test,
        p=cmp.p_value,
        p_min=cmp.p_min,
        decision=cmp.decision,
        best_matched_pct=best_pct,
        text=text,
        confidence=ci.confidence,
        ci_reliable=cmp.ci_reliable,
    )


def _order(controllers: Iterable[str], baseline: str) -> tuple[str, ...]:
    names = sorted(set(controllers))
    # paper order: passive, bp-ts, afsa-bp-ts; others by name after them
    rank = {"passive": 0, "bp-ts": 1, "afsa-bp-ts": 2}
    return tuple(sorted(names, key=lambda n: (n != baseline, rank.get(n, 9), n)))


def analyse_field(
    runs: Iterable[Run],
    selection: SelectionResult,
    *,
    settings: FieldSettings | None = None,
    controllers: Sequence[str] | None = None,
) -> FieldResults:
    """Table 6, all-runs statistics and ISO 2631-1 values of a campaign.

    Parameters
    ----------
    runs
        The campaign's runs (the same the selection saw; excluded runs are skipped).
    selection
        The best-matched runs (:func:`fieldkit.analysis.selection.select_best_runs`).
    settings
        Baseline, metrics, window, bootstrap and test settings.
    controllers
        Table order (default: baseline, then the paper's order, then by name).
    """
    s = settings or FieldSettings()
    valid = set(selection.candidates)
    by_id = {r.meta.run_id: r for r in runs}
    missing = sorted(set(selection.selected.values()) - set(by_id))
    if missing:
        raise AnalysisError(f"field results: selected run(s) {missing} not among the runs given")
    if s.baseline not in selection.selected:
        raise AnalysisError(
            f"field results: no best-matched run for the baseline {s.baseline!r}; "
            f"selected: {dict(selection.selected)}"
        )
    records = [run_metrics(by_id[rid], s) for rid in sorted(valid) if rid in by_id]
    table = pd.DataFrame(records)
    table["selected"] = table["run_id"].isin(set(selection.selected.values()))
    ctrls = (
        tuple(controllers) if controllers is not None else _order(selection.selected, s.baseline)
    )
    summaries = []
    for c in ctrls:
        vals = table[table["controller"] == c]
        for m in s.metrics:
            x = vals[f"rms_{m.key}"].to_numpy(dtype=np.float64)
            if x.size < 2:
                continue
            summ = summarize(
                x,
                name=f"rms_{m.key}",
                n_resamples=s.n_resamples,
                seed=s.seed,
                confidence=s.confidence,
            )
            summaries.append({"controller": c, "metric": m.key, "unit": m.unit, **summ.to_dict()})
    pairs = [(s.baseline, c) for c in ctrls if c != s.baseline]
    actives = [c for c in ctrls if c != s.baseline]
    pairs += list(itertools.combinations(actives, 2))
    comps: list[ControllerComparison] = []
    for base, ctrl in pairs:
        xb = table.loc[table["controller"] == base]
        xc = table.loc[table["controller"] == ctrl]
        if len(xb) < 2 or len(xc) < 2:
            continue
        comps.extend(
            compare_controllers(
                xb[f"rms_{m.key}"].to_numpy(dtype=np.float64),
                xc[f"rms_{m.key}"].to_numpy(dtype=np.float64),
                metric=m.key,
                baseline=base,
                controller=ctrl,
                confidence=s.confidence,
                n_resamples=s.n_resamples,
                seed=s.seed,
                alpha=s.alpha,
            )
            for m in s.metrics
        )
    return FieldResults(
        settings=s,
        selected=dict(selection.selected),
        controllers=ctrls,
        runs=table,
        summaries=pd.DataFrame(summaries),
        comparisons=tuple(comps),
    )


def improvement_table(
    values: Mapping[str, Mapping[str, float]], baseline: str = "passive"
) -> pd.DataFrame:
    """Improvement rate [%] of every controller and metric against ``baseline`` (rows =
    metrics, columns = controllers), the layout of Fig. 11's bars."""
    if baseline not in values:
        raise AnalysisError(f"improvement table: no baseline row {baseline!r}")
    data = {
        c: {k: improvement_rate(values[baseline][k], v) for k, v in per.items()}
        for c, per in values.items()
        if c != baseline
    }
    return pd.DataFrame(data)
