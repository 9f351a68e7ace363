"""The operator's whole-body vibration exposure as a report section (ISO 2631-1, Directive
2002/44/EC).

:func:`exposure_section` evaluates every valid run at the seat
(:func:`fieldkit.analysis.exposure.exposure_by_controller`) and states the seat position
and where it came from, the working day, and whether a recorded seat accelerometer or the
rigid-body estimate was used; then a table per controller (``exposure``), a table per run
(``exposure_runs``, summarised in the PDF) and A(8) per controller with its CI against the
EU action and limit values (static PNG and interactive chart). Definitions:
``docs/exposure.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from fieldkit.analysis.exposure import (
    AXES,
    BASIC_METHOD_MAX_CREST,
    COMFORT_FACTORS,
    DEFAULT_SEAT_SOURCE,
    DEFAULT_WORKING_DAY_H,
    EXPOSURE_ACTION_VALUE_MPS2,
    EXPOSURE_LIMIT_VALUE_MPS2,
    HEALTH_FACTORS,
    REFERENCE_DURATION_H,
    SEAT_CHANNELS,
    SEAT_WEIGHTINGS,
    ExposureResults,
    exposure_by_controller,
    has_seat_inputs,
)
from fieldkit.analysis.field import FieldResults
from fieldkit.core.run import Run
from fieldkit.core.units import axis_label, pretty_unit
from fieldkit.report.html import FigureBlock, Section, TableBlock
from fieldkit.report.interactive import Chart, base_layout, chart, text
from fieldkit.report.style import SINGLE_COLUMN_IN, controller_style, figure_style

TITLE = "Operator exposure (ISO 2631-1, 2002/44/EC)"
"""Heading of the section."""
_LIMIT_STYLE = {
    "eav": ("Exposure action value", EXPOSURE_ACTION_VALUE_MPS2, "--", "dash", "#E69F00"),
    "elv": ("Exposure limit value", EXPOSURE_LIMIT_VALUE_MPS2, "-.", "dashdot", "#CC0000"),
}
"""Label, A(8) [m/s^2], matplotlib and Plotly dash, colour of the two EU values."""


def _hours_text(h: float) -> str:
    if not math.isfinite(h):
        return "never"
    if h < 1.0:
        return f"{h * 60:.0f} min"
    return f"{h:.1f} h"


def _position_paragraph(res: ExposureResults) -> str:
    counts: dict[tuple[str, str], int] = {}
    for pos, src in zip(res.runs["seat_position_m"], res.runs["seat_position_source"], strict=True):
        counts[(str(pos), str(src))] = counts.get((str(pos), str(src)), 0) + 1
    frame = "(body frame: x forward of the centre of mass, y left, z up)"
    if len(counts) == 1:
        ((pos, src),) = counts
        out = f"Seat position [{pos.strip('[]')}] m {frame}, from {src}."
    else:
        parts = [
            f"[{pos.strip('[]')}] m from {src} ({n} run{'s' if n != 1 else ''})"
            for (pos, src), n in sorted(counts.items())
        ]
        out = f"Seat positions {frame}: " + "; ".join(parts) + "."
    if any(src == DEFAULT_SEAT_SOURCE for _, src in counts):
        out += (
            " The default is assumed, not measured: set [seat] position_m = [x, y, z] in "
            "campaign.toml or in the channel map to state the sprayer's own."
        )
    return out


def _signal_paragraph(res: ExposureResults) -> str:
    kinds = res.runs["seat_signal"].value_counts()
    parts = [f"{kind} in {n} run{'s' if n != 1 else ''}" for kind, n in sorted(kinds.items())]
    out = "Seat acceleration: " + "; ".join(parts) + "."
    if any("estimate" in str(k) for k in kinds.index):
        used = sorted({c for text_ in res.runs["seat_inputs"] for c in str(text_).split(", ")})
        estimate_inputs = [c for c in used if not c.startswith("seat_acc_")]
        missing = [
            c for c in ("pitch", "roll", "pitch_rate", "roll_rate") if c not in estimate_inputs
        ]
        out += (
            " The estimate is the specific force an accelerometer fixed to the body at the "
            "seat reads (rigid body, docs/exposure.md), from "
            + ", ".join(estimate_inputs)
            + (
                f"; {', '.join(missing)} not held by the runs, counted as zero (no tilt "
                "gravity or centripetal terms from them)"
                if missing
                else " (tilt gravity and centripetal terms included)"
            )
            + ". The 7-DOF body has no surge, sway or yaw, and the seat cushion's own dynamics "
            "are not modelled. A run that records "
            + ", ".join(SEAT_CHANNELS.values())
            + " uses them instead."
        )
    return out


def _method_paragraph(res: ExposureResults) -> str:
    k_h = ", ".join(f"{HEALTH_FACTORS[a]:g}" for a in AXES)
    k_c = ", ".join(f"{COMFORT_FACTORS[a]:g}" for a in AXES)
    t = res.working_day_h
    return (
        f"Frequency weighting {SEAT_WEIGHTINGS['x']} on x and y, {SEAT_WEIGHTINGS['z']} on z "
        "(ISO 2631-1:1997 §7.2.2, Table 1); axis factors k = "
        f"{k_h} (x, y, z) for health, seated (§7.2.3), and {k_c} for comfort on the seat "
        "surface (§8.2.3); vector sum a_v = sqrt(sum (k a_w)^2) (§6.5); comfort reaction of "
        "Annex C.2.3 to a_v with the comfort factors (overlapping bands: a value in two has "
        f"both). A(8) (Directive 2002/44/EC Annex B.1) for a working day of {t:g} h of "
        f"driving at the vibration of each run: the highest of 1.4 a_wx, 1.4 a_wy and a_wz, "
        f"times sqrt({t:g} h / {REFERENCE_DURATION_H:g} h); compared with the exposure action "
        f"value {EXPOSURE_ACTION_VALUE_MPS2:g} m/s^2 and the limit value "
        f"{EXPOSURE_LIMIT_VALUE_MPS2:g} m/s^2 (Art. 3(2)). Hours to each = "
        f"{REFERENCE_DURATION_H:g} h x (value / max k a_w)^2. Per controller: arithmetic "
        f"means over the valid runs; the A(8) CI is the bootstrap CI of the mean "
        f"({res.confidence:.0%})."
    )


def _bullet(label: str, row: pd.Series, t_h: float) -> str:
    ci = (
        f"{row['a8_ci_low']:.2f} to {row['a8_ci_high']:.2f}, {row['a8_ci_method']}"
        if math.isfinite(row["a8_ci_low"])
        else "no CI from one run"
    )
    return (
        f"{label}: A(8) = {row['a8']:.2f} m/s^2 ({ci}, n = {row['n_runs']}) for {t_h:g} h of "
        f"driving, {row['verdict']}; the action value is reached after "
        f"{_hours_text(row['hours_to_eav'])} and the limit value after "
        f"{_hours_text(row['hours_to_elv'])} of driving a day; dominant axis "
        f"{row['dominant_axis']}; comfort: {row['comfort_reaction']} "
        f"(a_v = {row['a_v_comfort']:.2f} m/s^2)."
    )


def _controller_table(res: ExposureResults, field: FieldResults) -> pd.DataFrame:
    df = res.controllers.drop(columns=["working_day_h"]).copy()
    df.insert(0, "controller", [field.label(c) for c in df.pop("controller")])
    return df


def _runs_table(res: ExposureResults, field: FieldResults, order: Sequence[str]) -> pd.DataFrame:
    df = res.runs.copy()
    if "selected" in field.runs.columns:
        sel = dict(zip(field.runs["run_id"], field.runs["selected"], strict=True))
        df.insert(2, "selected", [bool(sel.get(r, False)) for r in df["run_id"]])
    rank = {c: i for i, c in enumerate(order)}
    df = df.sort_values(
        ["controller", "run_id"], key=lambda s: s.map(rank) if s.name == "controller" else s
    )
    return df.reset_index(drop=True)


def _runs_summary(runs: pd.DataFrame, field: FieldResults) -> pd.DataFrame:
    rows: list[dict[str, Any]] = []
    for ctrl, g in runs.groupby("controller", sort=False):
        a8 = g["a8"]
        rows.append(
            {
                "controller": field.label(str(ctrl)),
                "n_runs": len(g),
                "a8_min": float(a8.min()),
                "a8_median": float(a8.median()),
                "a8_max": float(a8.max()),
                "runs_above_eav": int((a8 > EXPOSURE_ACTION_VALUE_MPS2).sum()),
                "runs_above_elv": int((a8 > EXPOSURE_LIMIT_VALUE_MPS2).sum()),
                "crest_max": float(g["crest_max"].max()),
                "runs_crest_above_9": int((g["crest_max"] > BASIC_METHOD_MAX_CREST).sum()),
            }
        )
    return pd.DataFrame(rows)


def a8_figure(res: ExposureResults, field: FieldResults) -> Figure:
    """A(8) per controller (mean over runs, bootstrap CI bars) with the EU action and limit
    values as horizontal lines; legend above the axes."""
    df = res.controllers
    x = np.arange(len(df), dtype=float)
    est = df["a8"].to_numpy(dtype=float)
    low = np.where(np.isfinite(df["a8_ci_low"]), est - df["a8_ci_low"], 0.0)
    high = np.where(np.isfinite(df["a8_ci_high"]), df["a8_ci_high"] - est, 0.0)
    with figure_style():
        fig = Figure(figsize=(SINGLE_COLUMN_IN * 1.4, 2.6), layout="constrained")
        ax = fig.subplots()
        for i, ctrl in enumerate(df["controller"]):
            st = controller_style(str(ctrl))
            ax.bar(x[i], est[i], 0.6, color=st.color, hatch=st.hatch, edgecolor="white")
        ax.errorbar(x, est, yerr=[low, high], fmt="none", ecolor="black", capsize=3, lw=0.8)
        for i, v in enumerate(est):
            ax.annotate(
                f"{v:.2f}",
                (x[i] + 0.32, v),
                fontsize=6.0,
                va="center",
                ha="left",
            )
        handles = []
        unit = pretty_unit("m/s^2")
        for label, value, dash, _, colour in _LIMIT_STYLE.values():
            handles.append(
                ax.axhline(value, color=colour, ls=dash, lw=1.0, label=f"{label} {value:g} {unit}")
            )
        ax.set_xticks(x, [field.label(str(c)) for c in df["controller"]])
        ax.set_ylabel(axis_label(f"A(8), {res.working_day_h:g} h a day", "m/s^2"))
        top = max(float(np.nanmax(est + high)), EXPOSURE_LIMIT_VALUE_MPS2)
        ax.set_ylim(0.0, top * 1.15)
        ax.set_xlim(-0.6, len(df) - 0.4)
        ax.grid(axis="x", visible=False)
        fig.legend(handles=handles, loc="outside upper center", ncols=2, fontsize="x-small")
    return fig


def a8_chart(res: ExposureResults, field: FieldResults) -> Chart:
    """The interactive :func:`a8_figure`: bars with CI error bars and hover read-outs, the
    action and limit values as lines."""
    df = res.controllers
    n = len(df)
    unit = pretty_unit("m/s^2")
    labels = [field.label(str(c)) for c in df["controller"]]
    layout = base_layout(
        "", y_title=axis_label(f"A(8), {res.working_day_h:g} h a day", "m/s^2"), height_px=360
    )
    layout["xaxis"].update(
        {
            "tickvals": list(range(n)),
            "ticktext": [text(s) for s in labels],
            "range": [-0.6, n - 0.4],
            "showgrid": False,
        }
    )
    est = df["a8"].to_numpy(dtype=float)
    plus = (df["a8_ci_high"] - df["a8"]).to_numpy(dtype=float)
    minus = (df["a8"] - df["a8_ci_low"]).to_numpy(dtype=float)
    hover = [
        text(
            f"{lab}: A(8) = {r['a8']:.3f} {unit} (CI {r['a8_ci_low']:.3f} to "
            f"{r['a8_ci_high']:.3f}, {r['a8_ci_method']}, n = {r['n_runs']}); dominant axis "
            f"{r['dominant_axis']}; action value after {_hours_text(r['hours_to_eav'])}, "
            f"limit value after {_hours_text(r['hours_to_elv'])}"
        )
        for lab, (_, r) in zip(labels, df.iterrows(), strict=True)
    ]
    data: list[dict[str, Any]] = [
        {
            "type": "bar",
            "name": "A(8), mean over runs (CI)",
            "x": np.arange(n, dtype=float),
            "y": est,
            "width": 0.6,
            "marker": {"color": [controller_style(str(c)).color for c in df["controller"]]},
            "error_y": {
                "type": "data",
                "symmetric": False,
                "array": plus,
                "arrayminus": minus,
                "color": "#222222",
                "thickness": 1.2,
                "width": 5,
            },
            "text": hover,
            "textposition": "none",
            "hovertemplate": "%{text}<extra></extra>",
        }
    ]
    for label, value, _, dash, colour in _LIMIT_STYLE.values():
        data.append(
            {
                "type": "scatter",
                "mode": "lines",
                "name": text(f"{label} {value:g} {unit} (2002/44/EC)"),
                "x": [-0.6, n - 0.4],
                "y": [value, value],
                "line": {"color": colour, "dash": dash, "width": 1.5},
                "hovertemplate": text(f"{label}: {value:g} {unit}") + "<extra></extra>",
            }
        )
    return chart(data, layout)


def exposure_section(
    runs: Sequence[Run], field: FieldResults, *, working_day_h: float = DEFAULT_WORKING_DAY_H
) -> Section | None:
    """The ``exposure`` section: seat acceleration, A(8) and the hours to the EU action and
    limit values per controller; None when no run can give a seat acceleration.

    Parameters
    ----------
    runs
        The campaign's runs; the valid ones (``field.runs``) are evaluated.
    field
        The field results: valid runs, controller order and labels, window, weighting method
        and bootstrap settings.
    working_day_h
        Daily driving time A(8) assumes [h].
    """
    valid = set(field.runs["run_id"]) if "run_id" in field.runs.columns else set()
    chosen = [r for r in runs if r.meta.run_id in valid]
    usable = [r for r in chosen if has_seat_inputs(r)]
    if not usable:
        return None
    s = field.settings
    res = exposure_by_controller(
        usable,
        controllers=field.controllers,
        working_day_h=working_day_h,
        window_s=s.window_s,
        method="fft" if s.comfort_method == "fft" else "iir",
        confidence=s.confidence,
        n_resamples=s.n_resamples,
        seed=s.seed,
    )
    order = list(res.controllers["controller"])
    paragraphs = [
        _position_paragraph(res),
        _signal_paragraph(res),
        _method_paragraph(res),
    ]
    left_out = len(chosen) - len(usable)
    if left_out:
        paragraphs.append(
            f"{left_out} valid run(s) hold neither a seat accelerometer nor body_acc, "
            "pitch_acc and roll_acc and are left out."
        )
    crest = float(res.runs["crest_max"].max())
    if math.isfinite(crest):
        paragraphs.append(
            f"Largest crest factor of a weighted seat axis: {crest:.1f} (ISO 2631-1 §6.2.1 "
            f"accepts the RMS method up to {BASIC_METHOD_MAX_CREST:g})."
        )
    bullets = tuple(
        _bullet(field.label(str(row["controller"])), row, res.working_day_h)
        for _, row in res.controllers.iterrows()
    )
    per_ctrl = TableBlock.from_frame(
        "exposure",
        _controller_table(res, field),
        title="Operator exposure per controller (mean over valid runs)",
        caption=(
            "a_w: weighted RMS at the seat per axis; k: health factors; a_v_comfort, "
            "a_v_health: vector sums with the comfort and health factors; a8: A(8) for "
            f"{res.working_day_h:g} h of driving with its bootstrap CI; hours_to_eav, "
            "hours_to_elv: daily driving time to the action (0.5) and limit (1.15) values. "
            "Accelerations in m/s^2, times in h."
        ),
        wide=True,
    )
    per_ctrl = dataclasses.replace(per_ctrl, key_columns=("controller",))
    runs_df = _runs_table(res, field, order)
    per_run = TableBlock.from_frame(
        "exposure_runs",
        runs_df,
        title="Operator exposure per run (valid runs)",
        caption=(
            "Per run: a_w and k a_w per axis, vector sums, comfort reaction, A(8), hours to "
            "the action and limit values [h], largest crest factor, the seat signal and the "
            "seat position used [m]. Accelerations in m/s^2."
        ),
        wide=True,
    )
    per_run = dataclasses.replace(
        per_run,
        run_column="run_id",
        key_columns=("run_id",),
        print_frame=_runs_summary(runs_df, field),
        print_note=(
            "Summary per controller (A(8) in m/s^2); every run's values are in "
            "tables/exposure_runs.csv and the HTML report."
        ),
    )
    fig = FigureBlock.from_figure(
        "exposure_a8",
        a8_figure(res, field),
        title="Daily exposure A(8) per controller",
        caption=(
            f"Mean A(8) over the valid runs for {res.working_day_h:g} h of driving a day, "
            f"bars: {res.confidence:.0%} bootstrap CI of the mean; lines: the exposure action "
            f"value {EXPOSURE_ACTION_VALUE_MPS2:g} m/s^2 and limit value "
            f"{EXPOSURE_LIMIT_VALUE_MPS2:g} m/s^2 of Directive 2002/44/EC."
        ),
    )
    fig = dataclasses.replace(fig, chart=a8_chart(res, field))
    return Section(
        "exposure",
        TITLE,
        paragraphs=tuple(paragraphs),
        tables=(per_ctrl, per_run),
        figures=(fig,),
        bullets=bullets,
    )
