"""The report's "Why the field differs from the simulation" section.

From the campaign's recordings alone (:func:`fieldkit.checks.gap.field_gap`): what the
design model promises on the reconstructed road, each identified field effect's share, and
the measured improvement, per controller and axis, as a waterfall chart (a static PNG for
the PDF, a Plotly waterfall for the HTML) with the identified effects and their
uncertainties. The method: ``docs/field.md``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

from fieldkit.report.html import FigureBlock, Section, TableBlock
from fieldkit.report.interactive import Chart, base_layout, chart, text

if TYPE_CHECKING:
    from fieldkit.checks.gap import FieldGap
    from fieldkit.checks.identify import IdentifiedVehicle
    from fieldkit.core.executor import Executor
    from fieldkit.plant.params import PlantParams
    from fieldkit.store import RunStore

REPORT_RUNS_PER_CONTROLLER = 6
"""Runs per controller the report's waterfall replays (a seeded subset; the measured step
uses every usable run): a third of a 20-run campaign's replays, so the report stays within
the demo's time; ``fieldkit gap`` replays every run."""


def _axis_label(axis: str) -> str:
    return {"body": "body", "pitch": "pitch", "roll": "roll"}.get(axis.split("_")[0], axis)


def waterfall_chart(gap: FieldGap) -> Chart:
    """Plotly waterfall of every active controller: per axis, the model's promise, each
    effect's change (cumulative), and the measured improvement [%]."""
    wf = gap.waterfall
    steps = list(gap.steps)
    data: list[dict[str, Any]] = []
    for ctrl in gap.controllers:
        for axis in dict.fromkeys(wf.loc[wf["controller"] == ctrl, "axis"]):
            sub = wf[(wf["controller"] == ctrl) & (wf["axis"] == axis)].set_index("step")
            vals = [
                float(sub.loc[s, "improvement_pct"]) if s in sub.index else math.nan for s in steps
            ]
            measure, y, prev = [], [], 0.0
            for s, v in zip(steps, vals, strict=True):
                if s in ("model", "measured"):
                    measure.append("absolute")
                    y.append(v)
                else:
                    measure.append("relative")
                    y.append(v - prev if math.isfinite(v) else 0.0)
                if math.isfinite(v):
                    prev = v
            data.append(
                {
                    "type": "waterfall",
                    "name": text(f"{ctrl} {_axis_label(str(axis))}"),
                    "x": [[text(ctrl)] * len(steps), [text(s) for s in steps]],
                    "measure": measure,
                    "y": y,
                    "offsetgroup": text(str(axis)),
                    "hovertemplate": "%{x}: %{y:.1f} %<extra>%{fullData.name}</extra>",
                }
            )
    layout = base_layout(
        "Improvement over passive: model, field effects, measured",
        y_title="RMS improvement [%]",
        height_px=420,
    )
    layout["waterfallgroupgap"] = 0.25
    return chart(data, layout)


def gap_tables(gap: FieldGap) -> tuple[TableBlock, ...]:
    """The identified effects and the waterfall (one row per controller and axis)."""
    wide = gap.waterfall.pivot_table(
        index=["controller", "axis"], columns="step", values="improvement_pct", sort=False
    )
    wide = wide[[s for s in gap.steps if s in wide.columns]].reset_index()
    return (
        TableBlock.from_frame(
            "gap_effects", gap.effects, title="Field effects identified from the recordings"
        ),
        TableBlock.from_frame(
            "gap_waterfall",
            wide.round(2),
            title="Improvement [%]: model, with each effect added (cumulative), measured",
            wide=True,
        ),
    )


def _tie_sentence(gap: FieldGap) -> str:
    wf = gap.waterfall
    meas = wf[wf["step"] == "measured"].pivot_table(
        index="controller", columns="axis", values="improvement_pct", sort=False
    )
    if not {"bp-ts", "afsa-bp-ts"} <= set(meas.index):
        return ""
    diff = (meas.loc["afsa-bp-ts"] - meas.loc["bp-ts"]).abs().max()
    return (
        f"BP&T-S is reported as it comes out: its measured improvement differs from "
        f"AFSA-BP&T-S's by at most {diff:.1f} points on any axis, because fieldkit's BP and "
        "AFSA-BP networks tie in simulation (docs/control.md); the paper's field rows differ "
        "(9.0 / 9.5 / 23.2 % against 18.3 / 23.3 / 27.7 %)."
    )


def gap_section(
    store: RunStore,
    plant: PlantParams,
    *,
    executor: Executor | None = None,
    identified: IdentifiedVehicle | None = None,
    campaign: str | None = None,
) -> Section:
    """The section from ``store``'s runs on the design model ``plant`` (the effects
    ``identified`` from them, or identified here)."""
    from fieldkit.checks.gap import GapSettings, field_gap

    settings = GapSettings(runs_per_controller=REPORT_RUNS_PER_CONTROLLER)
    found = field_gap(
        store,
        plant,
        executor=executor,
        identified=identified,
        campaign=campaign,
        settings=settings,
    )
    paragraphs = [
        (
            "From the recordings alone, without the campaign's truth: the road reconstructed under "
            "each run (method (a), docs/checks.md); on it, what the design model the controllers "
            "were tuned on promises ('model'); the field effects identified from the data (valve "
            "commands against strut pressure and motion, the force balance, the static "
            "pressures), added one at a time and cumulatively; and the improvement measured on "
            "the recorded runs ('measured'). The last cumulative step against 'measured' is what "
            "the identified effects leave unexplained. The waterfall replays a seeded subset "
            f"of {REPORT_RUNS_PER_CONTROLLER} runs per controller (fieldkit gap STORE "
            "replays every run)."
        ),
    ]
    tie = _tie_sentence(found)
    if tie:
        paragraphs.append(tie)
    bullets = tuple(found.notes)
    fig = FigureBlock.from_figure(
        "gap_waterfall",
        found.plot(),
        title="Why the field differs from the simulation",
        caption="Per controller and axis: the design model's improvement on the "
        "reconstructed roads, each identified effect's change (cumulative) and the measured "
        "improvement of the recorded runs [%].",
        chart=waterfall_chart(found),
    )
    return Section(
        "gap",
        "Why the field differs from the simulation",
        paragraphs=tuple(paragraphs),
        tables=gap_tables(found),
        figures=(fig,),
        bullets=bullets,
    )
