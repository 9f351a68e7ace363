"""Page one of the report: the answer, per active controller, before any detail.

The summary section holds, in this order: one verdict line per active controller (the
sprung-mass RMS over all valid runs with its CI, n, the deciding permutation test's p and
the best-matched run's figure beside it), the verdict table of every axis (with the paper's
Table 6 value), a small figure of the improvements with their CI bars, a trust line (runs
excluded and why; whether n was enough, from the permutation test's resolution and the
trial plan of :mod:`fieldkit.analysis.planning`). :func:`plan_block` is the plan as a
table for the statistics.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from fieldkit.analysis.field import (
    AXIS_NAMES,
    CONTROLLER_LABELS,
    FieldResults,
    Verdict,
    axis_label,
)
from fieldkit.analysis.planning import PlanSettings, plan_runs
from fieldkit.analysis.selection import SelectionResult
from fieldkit.analysis.statistics import DECIDING_TEST, MIN_RUNS_RELIABLE_CI, format_p
from fieldkit.core.errors import AnalysisError
from fieldkit.core.paper import paper_table
from fieldkit.core.run import Run
from fieldkit.report.html import FigureBlock, Section, TableBlock
from fieldkit.report.interactive import Chart, base_layout, chart, text
from fieldkit.report.style import controller_style, figure_style

SUMMARY_FIGURE_IN = (6.5, 2.6)
"""Size of page one's figure [in] (width x height): fits A4 portrait with 20 mm margins."""


def _label(ctrl: str) -> str:
    return CONTROLLER_LABELS.get(ctrl, ctrl)


def exclusion_reason(reason: str) -> str:
    """The kind of a selection exclusion reason, for counting: ``"quality error"``,
    ``"speed off target"``, ``"incomplete"``, ``"missing channel"``, else the reason up to
    its first colon."""
    for prefix, kind in (
        ("quality error", "quality error"),
        ("mean speed", "speed off target"),
        ("completeness", "incomplete"),
        ("missing channel", "missing channel"),
    ):
        if reason.startswith(prefix):
            return kind
    return reason.split(":", 1)[0].strip() or "other"


def exclusion_text(selection: SelectionResult, runs: Sequence[Run]) -> str:
    """``"3 of 15 runs excluded: 1 incomplete, 1 quality error (1 dropout), 1 speed off
    target (reasons per run under data quality)."`` or ``"No run of 15 excluded ..."``;
    quality errors are counted by the error flags' codes."""
    excluded = selection.excluded
    if not excluded:
        return f"No run of {len(runs)} excluded by the selection's gates."
    by_id = {r.meta.run_id: r for r in runs}
    kinds: Counter[str] = Counter()
    codes: Counter[str] = Counter()
    for rid, reason in excluded.items():
        kind = exclusion_reason(reason)
        kinds[kind] += 1
        if kind == "quality error" and rid in by_id:
            codes.update({q.code for q in by_id[rid].quality if q.severity == "error"})
    parts = []
    for kind, n in sorted(kinds.items()):
        if kind == "quality error" and codes:
            inner = ", ".join(f"{k} {c}" for c, k in sorted(codes.items()))
            parts.append(f"{n} quality error{'s' if n > 1 else ''} ({inner})")
        else:
            parts.append(f"{n} {kind}")
    return (
        f"{len(excluded)} of {len(runs)} runs excluded: {', '.join(parts)} (reasons per run "
        "under data quality)."
    )


def _plan(field: FieldResults, settings: PlanSettings) -> pd.DataFrame | None:
    try:
        return plan_runs(
            field.runs,
            baseline=field.settings.baseline,
            metrics=field.settings.metrics,
            settings=settings,
            controllers=field.controllers,
        )
    except AnalysisError:
        return None


def n_enough_text(
    field: FieldResults, verdicts: Sequence[Verdict], plan: pd.DataFrame | None
) -> str:
    """Whether n was enough: the permutation test's resolution against alpha, the
    bootstrap CIs' reliability, and today's runs against the plan's targets."""
    alpha = field.settings.alpha
    if not verdicts:
        return (
            "Fewer than 2 valid runs of some controller: no test or CI is possible; only the "
            "best-matched runs are compared."
        )
    small = [v for v in verdicts if v.decision == "n too small"]
    if small:
        v = small[0]
        text = (
            f"n is too small for the {DECIDING_TEST} test to reach significance at alpha = "
            f"{alpha:g}: the smallest attainable {DECIDING_TEST} p is {v.p_min:.2g} with "
            f"{v.n_baseline} + {v.n_controller} runs, so no difference can be significant."
        )
    else:
        p_min = max(v.p_min for v in verdicts)
        text = (
            f"n is enough for the {DECIDING_TEST} test to reach significance at alpha = "
            f"{alpha:g}: the smallest attainable {DECIDING_TEST} p is {p_min:.2g}."
        )
    if any(not v.ci_reliable for v in verdicts):
        text += (
            f" Fewer than {MIN_RUNS_RELIABLE_CI} runs per group: the bootstrap CIs are "
            "indicative only."
        )
    if plan is not None and not plan.empty:
        n_now = plan[["n_baseline", "n_controller"]].min(axis=1)
        ok_hw = int((plan["runs_for_half_width"] <= n_now).sum())
        ok_pw = int((plan["runs_for_power"] <= n_now).sum())
        worst = plan.iloc[int(np.argmax(plan["runs_for_half_width"].to_numpy()))]
        r0 = plan.iloc[0]
        need = worst.runs_for_half_width
        need_text = f"{int(need)}" if math.isfinite(need) else f"more than {int(r0.max_runs)}"
        spec = {m.key: m for m in field.settings.metrics}[str(worst.metric)]
        text += (
            f" Against the plan (CI +-{r0.half_width_target_pct:g} points, "
            f"{r0.power_target:.0%} power at {r0.difference_pct:g} points): today's runs meet "
            f"the CI target on {ok_hw} of {len(plan)} controller-axis pairs and the power "
            f"target on {ok_pw} of {len(plan)}; the most demanding pair needs {need_text} runs "
            f"per controller ({_label(str(worst.controller))} {axis_label(spec)})."
        )
        n_min = int(n_now.min())
        if n_min < MIN_RUNS_RELIABLE_CI:
            text += (
                f" The plan rests on spreads from {n_min} runs per group: a rough guide, to "
                "be redone after the next trial."
            )
    return text


def verdict_print_frame(verdicts: Sequence[Verdict]) -> pd.DataFrame:
    """:func:`verdict_frame` as the PDF prints it, narrow enough for portrait A4: the CI as
    one range, the deciding test named in the p column's heading, numbers as shown."""
    paper = paper_table("table6").improvement_pct
    rows = []
    for v in verdicts:
        ref = paper.get(v.controller, {}).get(v.metric, math.nan)
        rows.append(
            {
                "controller": _label(v.controller),
                "axis": AXIS_NAMES.get(v.metric, v.label),
                "all runs [%]": f"{v.improvement_pct:.1f}",
                f"{v.confidence:.0%} CI [%]": f"{v.ci_low_pct:.1f} to {v.ci_high_pct:.1f}",
                "CI method": v.ci_method.removeprefix("bootstrap "),
                "n": f"{v.n_baseline} + {v.n_controller}",
                f"{v.test} p": format_p(v.p).removeprefix("= "),
                "p_min": f"{v.p_min:.2g}",
                "decision": v.decision,
                "best run [%]": f"{v.best_matched_pct:.1f}",
                "paper [%]": f"{ref:.1f}" if math.isfinite(ref) else "-",
            }
        )
    return pd.DataFrame(rows)


def verdict_frame(field: FieldResults, verdicts: Sequence[Verdict]) -> pd.DataFrame:
    """Page one's table: per controller and axis the all-runs improvement with its CI,
    method, n, deciding test, p, smallest attainable p, decision, the best-matched run's
    improvement and the paper's Table 6 value [%]."""
    paper = paper_table("table6").improvement_pct
    rows = [
        {
            "controller": _label(v.controller),
            "axis": v.label,
            "improvement [%]": v.improvement_pct,
            "CI low [%]": v.ci_low_pct,
            "CI high [%]": v.ci_high_pct,
            "CI method": v.ci_method,
            "n": f"{v.n_baseline} + {v.n_controller}",
            "test": v.test,
            "p": v.p,
            "p_min": v.p_min,
            "decision": v.decision,
            "best-matched [%]": v.best_matched_pct,
            "paper Table 6 [%]": paper.get(v.controller, {}).get(v.metric, math.nan),
        }
        for v in verdicts
    ]
    return pd.DataFrame(rows)


def plan_frame(field: FieldResults, plan: pd.DataFrame) -> pd.DataFrame:
    """The plan as shown: controller, axis, n now, CI half-width now, runs for the
    half-width target, power now, runs for the power target."""
    specs = {m.key: m for m in field.settings.metrics}
    if plan.empty:
        return plan
    r0 = plan.iloc[0]

    def runs(col: str) -> list[str]:
        return [f"{int(n)}" if math.isfinite(n) else f"> {int(r0.max_runs)}" for n in plan[col]]

    return pd.DataFrame(
        {
            "controller": [_label(str(c)) for c in plan["controller"]],
            "axis": [axis_label(specs[str(k)]) for k in plan["metric"]],
            "n now": [
                f"{a} + {b}" for a, b in zip(plan.n_baseline, plan.n_controller, strict=True)
            ],
            "CI +- now [pts]": plan["half_width_now_pct"],
            f"runs for CI +-{r0.half_width_target_pct:g} pts": runs("runs_for_half_width"),
            "power now": plan["power_now"],
            f"runs for {r0.power_target:.0%} power at {r0.difference_pct:g} pts": runs(
                "runs_for_power"
            ),
        }
    )


def plan_print_frame(shown: pd.DataFrame) -> pd.DataFrame:
    """:func:`plan_frame` with the half-width to 0.1 point and the power to 0.01, as
    printed."""
    out = shown.copy()
    out["CI +- now [pts]"] = [f"{x:.1f}" for x in out["CI +- now [pts]"]]
    out["power now"] = [f"{x:.2f}" for x in out["power now"]]
    return out


def _errors(vs: Sequence[Verdict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    est = np.array([v.improvement_pct for v in vs])
    lo = np.array([v.ci_low_pct for v in vs])
    hi = np.array([v.ci_high_pct for v in vs])
    return est, np.clip(est - lo, 0.0, None), np.clip(hi - est, 0.0, None)


def improvement_figure(
    verdicts: Sequence[Verdict], controllers: Sequence[str], axes: Sequence[str]
) -> Figure:
    """Grouped bars of the all-runs improvement [%] per axis and controller with their CI
    as error bars; the best-matched run's improvement as a black diamond; legend above
    the axes (never on the data)."""
    by = {(v.controller, v.label): v for v in verdicts}
    ctrls = [c for c in controllers if any((c, a) in by for a in axes)]
    width = 0.8 / max(len(ctrls), 1)
    x = np.arange(len(axes), dtype=float)
    with figure_style():
        fig = Figure(figsize=SUMMARY_FIGURE_IN, layout="constrained")
        ax = fig.subplots()
        handles: list[Any] = []
        best_handle: Any = None
        for j, c in enumerate(ctrls):
            st = controller_style(c)
            vs = [by[(c, a)] for a in axes if (c, a) in by]
            pos = np.array([x[i] for i, a in enumerate(axes) if (c, a) in by])
            pos = pos - 0.4 + width * (j + 0.5)
            est, down, up = _errors(vs)
            handles.append(
                ax.bar(
                    pos,
                    est,
                    width * 0.9,
                    yerr=np.vstack([down, up]),
                    capsize=3,
                    error_kw={"elinewidth": 0.9, "capthick": 0.9},
                    color=st.color,
                    hatch=st.hatch,
                    edgecolor="white",
                    linewidth=0.0,
                    label=f"{st.label} (all runs, 95 % CI)",
                )
            )
            (best_handle,) = ax.plot(
                pos + width * 0.22,  # beside the CI bar, not on it
                [v.best_matched_pct for v in vs],
                linestyle="none",
                marker="D",
                markersize=3.5,
                markerfacecolor="black",
                markeredgecolor="white",
                markeredgewidth=0.5,
                label="best-matched run",
            )
        if best_handle is not None:
            handles.append(best_handle)
        ax.axhline(0.0, color="black", linewidth=0.6)
        ax.set_xticks(x, list(axes))
        ax.set_ylabel("Improvement [%]")
        ax.grid(axis="x", visible=False)
        # above the axes, one row: never on the data
        fig.legend(
            handles=handles, loc="outside upper center", ncols=len(handles), fontsize="x-small"
        )
    return fig


def improvement_chart(
    verdicts: Sequence[Verdict], controllers: Sequence[str], axes: Sequence[str]
) -> Chart:
    """The interactive version of :func:`improvement_figure`: Plotly grouped bars with
    asymmetric ``error_y`` (the CI) and the best-matched runs as markers."""
    by = {(v.controller, v.label): v for v in verdicts}
    data: list[Mapping[str, Any]] = []
    for c in controllers:
        vs = [by[(c, a)] for a in axes if (c, a) in by]
        if not vs:
            continue
        st = controller_style(c)
        est, down, up = _errors(vs)
        hover = [
            f"{text(_label(c))}, {text(v.label)}<br>{v.improvement_pct:.1f} % "
            f"({v.confidence:.0%} CI {v.ci_low_pct:.1f} to {v.ci_high_pct:.1f}, {v.ci_method})"
            f"<br>n = {v.n_baseline} + {v.n_controller}, {v.test} p = {v.p:.2g} "
            f"(smallest attainable {v.p_min:.2g}): {v.decision}"
            for v in vs
        ]
        data.append(
            {
                "type": "bar",
                "name": text(f"{st.label} (all runs, 95 % CI)"),
                "x": [v.label for v in vs],
                "y": [float(e) for e in est],
                "error_y": {
                    "type": "data",
                    "symmetric": False,
                    "array": [float(u) for u in up],
                    "arrayminus": [float(d) for d in down],
                },
                "marker": {"color": st.color},
                "offsetgroup": c,
                "hovertext": hover,
                "hoverinfo": "text",
            }
        )
        data.append(
            {
                "type": "scatter",
                "mode": "markers",
                "name": text(f"{st.label}, best-matched run"),
                "x": [v.label for v in vs],
                "y": [float(v.best_matched_pct) for v in vs],
                "marker": {"symbol": "diamond", "color": "black", "size": 7},
                "offsetgroup": c,
                "hovertemplate": "best-matched run: %{y:.1f} %<extra></extra>",
            }
        )
    layout = base_layout("", x_title="Axis", y_title="Improvement [%]", height_px=320)
    layout["barmode"] = "group"
    layout["scattermode"] = "group"
    return chart(data, layout)


def _plan_block(field: FieldResults, plan: pd.DataFrame) -> TableBlock | None:
    if plan.empty:
        return None
    r0 = plan.iloc[0]
    shown = plan_frame(field, plan)
    block = TableBlock.from_frame(
        "plan",
        shown,
        title="Plan for the next trial: runs per controller",
        caption=(
            f"From today's spread: runs per controller for a {r0.confidence:.0%} CI of "
            f"+-{r0.half_width_target_pct:g} points on the improvement (delta method) and for "
            f"{r0.power_target:.0%} power to detect {r0.difference_pct:g} points (two-sided "
            f"t-test, alpha = {r0.alpha:g}); `fieldkit plan STORE` for other targets."
        ),
        float_format="{:.3g}",
    )
    return dataclasses.replace(block, print_frame=plan_print_frame(shown))


def plan_block(field: FieldResults, settings: PlanSettings | None = None) -> TableBlock | None:
    """The trial plan as a report table (``tables/plan.csv``): per active controller and
    axis the runs per controller for the CI half-width and power targets (default CI
    +-2 points, 80 % power at 5 points); None when a controller has fewer than 2 valid
    runs. Page one states its outcome in the trust line; this table goes with the
    statistics."""
    plan = _plan(field, settings or PlanSettings())
    return None if plan is None else _plan_block(field, plan)


def summary_section(
    runs: Sequence[Run],
    selection: SelectionResult,
    field: FieldResults,
    *,
    compare_notes: Sequence[str] = (),
    plan_settings: PlanSettings | None = None,
    include_plan: bool = False,
) -> Section:
    """The summary section (key ``summary``): the verdict lines, the verdict table, the
    improvement figure and the trust line (with the trial plan's outcome).

    Parameters
    ----------
    runs
        Every run of the campaign.
    selection, field
        The selection and the field results of these runs.
    compare_notes
        Field-against-simulation notes (shown under Table 6, all runs; page one points there).
    plan_settings
        Targets of the trial plan (default :class:`PlanSettings`: CI +-2 points, 80 % power
        at 5 points).
    include_plan
        Add the plan table (:func:`plan_block`) to this section; by default the trust line
        states its outcome and the table goes with the statistics, so page one fits one A4
        page.
    """
    verdicts = field.verdicts()
    metrics = field.settings.metrics
    first = metrics[0].key if metrics else ""
    lead = tuple(v.text + "." for v in verdicts if v.metric == first)
    plan = _plan(field, plan_settings or PlanSettings())
    sel_text = ", ".join(f"{_label(c)} {rid}" for c, rid in field.selected.items())
    paragraphs = [
        exclusion_text(selection, runs) + " " + n_enough_text(field, verdicts, plan),
        (
            f"Significance is decided by the two-sided {DECIDING_TEST} test of the difference "
            f"of mean RMS (Welch's t-test beside it in the statistics table); CIs by bootstrap "
            f"(BCa, percentile where BCa is undefined), indicative below {MIN_RUNS_RELIABLE_CI} "
            f"runs per group. Best-matched runs (§3.2 selection, the paper's method): {sel_text}."
        ),
    ]
    agree = [n for n in compare_notes if "direction agrees" in n]
    disagree = [n.split(":", 1)[0] for n in compare_notes if "direction DISAGREES" in n]
    if agree or disagree:
        text = (
            f"Field against simulation: the direction agrees on {len(agree)} of "
            f"{len(agree) + len(disagree)} controller-axis pairs"
        )
        if disagree:
            text += ", not for " + "; ".join(disagree)
        paragraphs.append(text + " (values and reasons under Table 6, all runs).")
    if not verdicts:
        paragraphs.insert(
            0,
            "Fewer than two valid runs per controller: only the best-matched runs are "
            "compared, with no confidence interval.",
        )
    tables: list[TableBlock] = []
    figures: list[FigureBlock] = []
    if verdicts:
        vt = TableBlock.from_frame(
            "verdicts",
            verdict_frame(field, verdicts),
            title="Improvement over all valid runs, per controller and axis",
            caption=(
                f"Improvement = (passive - controller) / passive x 100 % of the mean RMS; "
                f"p of the {DECIDING_TEST} test, p_min its smallest attainable value with these "
                "n; best-matched: one run per controller (Table 6)."
            ),
            float_format="{:.4g}",
            wide=True,
        )
        tables.append(
            dataclasses.replace(
                vt,
                key_columns=("controller", "axis"),
                print_frame=verdict_print_frame(verdicts),
                print_note="Bootstrap CIs; best run: the best-matched run; paper: Table 6. "
                "Full precision in tables/verdicts.csv.",
            )
        )
        axes = [axis_label(m) for m in metrics]
        actives = [c for c in field.controllers if c != field.settings.baseline]
        fig = FigureBlock.from_figure(
            "summary_improvement",
            improvement_figure(verdicts, actives, axes),
            title="Improvement per axis and controller",
            caption=(
                "Bars: mean over all valid runs with the 95 % bootstrap CI"
                + (
                    f" (indicative: fewer than {MIN_RUNS_RELIABLE_CI} runs per group)"
                    if any(not v.ci_reliable for v in verdicts)
                    else ""
                )
                + "; diamonds: the best-matched run (Table 6)."
            ),
        )
        figures.append(dataclasses.replace(fig, chart=improvement_chart(verdicts, actives, axes)))
    if include_plan and plan is not None:
        block = _plan_block(field, plan)
        if block is not None:
            tables.append(block)
    return Section(
        "summary",
        "Summary",
        paragraphs=tuple(paragraphs),
        tables=tuple(tables),
        figures=tuple(figures),
        lead=lead,
    )
