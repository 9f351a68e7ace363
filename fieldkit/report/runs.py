"""One panel per run in the HTML report: traces, flags, selection scores, replay check.

:func:`runs_section` gives the ``runs`` section (HTML only; the PDF prints the per-run
tables' summaries instead): a sortable index of every run, excluded ones included, whose
run ids link to the runs' panels (:class:`~fieldkit.report.html.RunPanel`). A panel holds
the run's facts (controller, index, selection status, rank, score, speed, oil temperature,
duration, RMS, metadata), its quality flags, its selection component scores, its rows of
the observer and open-loop replay checks, and its body, pitch and roll traces as a
decimated chart that the page draws only when the panel is opened.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from fieldkit.analysis.field import FieldResults
from fieldkit.analysis.selection import COMPONENTS, SelectionResult
from fieldkit.core.run import QualityFlag, Run
from fieldkit.core.units import pretty_unit
from fieldkit.report.figures import BODY_CHANNELS
from fieldkit.report.html import RunPanel, Section, TableBlock
from fieldkit.report.interactive import Chart, time_history_chart

PANEL_POINTS = 1200
"""Most points per trace of a run panel's chart (the panels of a 60-run campaign stay near
2 MB of the HTML; Fig. 14 draws the best-matched runs at the full
:data:`~fieldkit.report.interactive.MAX_POINTS`)."""

CHECK_TABLES: Mapping[str, str] = {
    "observer": "Kalman observer",
    "replay_open_loop": "Open-loop replay",
}
"""Tables of the checks section whose per-run rows a panel shows, with their headings."""


def flag_line(flag: QualityFlag) -> str:
    """A quality flag as one line: ``"error dropout [body_acc]: message"``."""
    where = f" [{flag.channel}]" if flag.channel else ""
    return f"{flag.severity} {flag.code}{where}: {flag.message}"


def _num(value: object) -> float:
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return math.nan


def _check_rows(checks: Section | None) -> dict[str, dict[str, dict[str, Any]]]:
    """Run id -> check heading -> the run's row of that check table (run and controller
    columns left out, an empty ``error`` left out)."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    if checks is None:
        return out
    for t in checks.tables:
        if t.name not in CHECK_TABLES:
            continue
        key = "run" if "run" in t.frame.columns else "run_id"
        if key not in t.frame.columns:
            continue
        for rec in t.frame.to_dict("records"):
            row = {
                str(k): v
                for k, v in rec.items()
                if k not in (key, "controller") and not (k == "error" and not v)
            }
            out.setdefault(str(rec[key]), {})[CHECK_TABLES[t.name]] = row
    return out


def _metadata(run: Run) -> dict[str, str]:
    return {
        str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=str)
        for k, v in sorted(run.meta.extra.items())
    }


def _chart(run: Run, max_points: int) -> Chart | None:
    chans = [c for c in BODY_CHANNELS if c.column in run.data.columns]
    if not chans or len(run.data) < 2:
        return None
    return time_history_chart(
        {run.meta.controller: run.data},
        channels=chans,
        names={run.meta.controller: run.meta.run_id},
        max_points=max_points,
        row_height_px=150,
        dashed=False,
    )


def run_panel(
    run: Run,
    scores: pd.Series | None,
    field: FieldResults,
    *,
    rank_of: int = 0,
    replay: Mapping[str, Mapping[str, Any]] | None = None,
    max_points: int = PANEL_POINTS,
) -> RunPanel:
    """The panel of one run: ``scores`` is its row of the selection's score table (None: not
    in it), ``rank_of`` the number of ranked runs of its controller, ``replay`` its check
    rows by heading."""
    m = run.meta
    summary: dict[str, Any] = {
        "controller": field.label(m.controller),
        "run index": m.run_index,
        "usable": run.usable,
    }
    comp: dict[str, float] = {}
    if scores is not None:
        status = str(scores["status"])
        if field.selected.get(m.controller) == m.run_id:
            status += " (best-matched)"
        summary["selection status"] = status
        if scores.get("reason"):
            summary["reason"] = str(scores["reason"])
        rank = _num(scores.get("rank"))
        summary["rank"] = f"{int(rank)} of {rank_of}" if math.isfinite(rank) else "-"
        summary["total score [-]"] = _num(scores.get("total"))
        summary["speed mean [m/s]"] = _num(scores.get("speed_mean_mps"))
        summary["speed target [m/s]"] = _num(scores.get("speed_target_mps"))
        summary["speed std [m/s]"] = _num(scores.get("speed_std_mps"))
        summary["oil T start [degC]"] = _num(scores.get("oil_temperature_start_degc"))
        summary["duration [s]"] = _num(scores.get("duration_s"))
        comp = {c.replace("_", " "): _num(scores.get(f"score_{c}")) for c in COMPONENTS}
        comp["total"] = _num(scores.get("total"))
        if not any(math.isfinite(v) for v in comp.values()):
            comp = {}
    else:
        summary["selection status"] = "not in the selection"
        oil = m.oil_temperature_start_degc
        summary["oil T start [degC]"] = math.nan if oil is None else float(oil)
    metrics = field.runs[field.runs["run_id"] == m.run_id] if "run_id" in field.runs else None
    if metrics is not None and len(metrics):
        row = metrics.iloc[0]
        for mt in field.settings.metrics:
            col = f"rms_{mt.key}"
            if col in row.index:
                summary[f"RMS {mt.key} [{pretty_unit(mt.unit)}]"] = _num(row[col])
    if m.source_file:
        summary["source file"] = m.source_file
    meta = _metadata(run)
    if meta:
        summary["metadata"] = meta
    try:
        chart = _chart(run, max_points)
    except Exception as err:  # one odd run must not stop the report
        chart = None
        summary["traces"] = f"not drawn: {err}"
    return RunPanel(
        run_id=m.run_id,
        controller=m.controller,
        usable=run.usable,
        summary=summary,
        flags=tuple(flag_line(q) for q in run.quality),
        scores=comp,
        replay=dict(replay or {}),
        chart=chart,
    )


def _index_table(panels: Sequence[RunPanel]) -> pd.DataFrame:
    rows = []
    for p in panels:
        s = p.summary
        rows.append(
            {
                "run_id": p.run_id,
                "controller": p.controller,
                "usable": p.usable,
                "selection": s.get("selection status", "-"),
                "rank": s.get("rank", "-"),
                "total score [-]": s.get("total score [-]", math.nan),
                "speed mean [m/s]": s.get("speed mean [m/s]", math.nan),
                "oil T start [degC]": s.get("oil T start [degC]", math.nan),
                "duration [s]": s.get("duration [s]", math.nan),
                "flags": len(p.flags),
                "flag codes": ", ".join(sorted({f.split(" ")[1].rstrip(":") for f in p.flags})),
            }
        )
    return pd.DataFrame(rows)


def runs_section(
    runs: Sequence[Run],
    selection: SelectionResult,
    field: FieldResults,
    *,
    checks: Section | None = None,
    max_points: int = PANEL_POINTS,
) -> Section | None:
    """The ``runs`` section (HTML only): one :class:`~fieldkit.report.html.RunPanel` per
    run; ``checks`` is the observer / replay section whose per-run rows go in the panels.
    None when there is no run."""
    if not runs:
        return None
    table = selection.to_pandas()
    rows: dict[str, pd.Series] = {str(r["run_id"]): r for _, r in table.iterrows()}
    ranks = pd.to_numeric(table["rank"], errors="coerce") if "rank" in table else None
    per_ctrl: dict[str, int] = {}
    if ranks is not None:
        per_ctrl = {
            str(k): int(v) for k, v in table[ranks.notna()].groupby("controller").size().items()
        }
    checked = _check_rows(checks)
    order = {c: i for i, c in enumerate(field.controllers)}

    def key(r: Run) -> tuple[int, str, int, str]:
        m = r.meta
        return (order.get(m.controller, len(order)), m.controller, m.run_index, m.run_id)

    panels = [
        run_panel(
            r,
            rows.get(r.meta.run_id),
            field,
            rank_of=per_ctrl.get(r.meta.controller, 0),
            replay=checked.get(r.meta.run_id),
            max_points=max_points,
        )
        for r in sorted(runs, key=key)
    ]
    index = TableBlock.from_frame(
        "runs",
        _index_table(panels),
        title="Every run: open its panel from its id",
        caption="Sort by a column heading, filter with the box; the panels below hold each "
        "run's traces, flags, selection scores and replay check.",
        wide=True,
        run_column="run_id",
    )
    n_bad = sum(not p.usable for p in panels)
    return Section(
        "runs",
        "Runs",
        paragraphs=(
            (
                f"{len(panels)} runs ({n_bad} not usable). Traces are drawn as a min/max "
                f"envelope of at most {max_points} points per channel (every peak kept); the "
                "run store and `fieldkit export` hold every sample."
            ),
        ),
        tables=(index,),
        runs=tuple(panels),
        html_only=True,
    )
