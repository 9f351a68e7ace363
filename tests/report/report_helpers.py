"""The shared report of the HTML, PDF and browser tests, built from the in-memory campaign of
:mod:`tests.analysis.selection_helpers` plus a run whose metadata holds ``<script>``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.selection import SelectionResult, select_best_runs
from fieldkit.analysis.tables import ComparisonTable
from fieldkit.core.run import Run
from fieldkit.report.build import ReportPaths, build_report, field_report_sections
from fieldkit.report.html import FigureBlock, Section
from fieldkit.report.provenance import Provenance, collect_provenance
from fieldkit.report.runs import runs_section
from tests.analysis.selection_helpers import make_run, road_responses, synthetic_runs

SCRIPT = '<script>alert("pwned")</script>'
"""Operator notes of the hostile run: must reach the HTML escaped."""


@dataclass(frozen=True)
class Built:
    paths: ReportPaths
    runs: list[Run]
    selection: SelectionResult
    field: FieldResults
    sections: list[Section]
    provenance: Provenance
    html: str


def report_campaign() -> list[Run]:
    """The selection tests' campaign plus a run whose metadata holds HTML."""
    runs = synthetic_runs(n_per_controller=4)
    hostile = make_run(
        "bp-ts",
        9,
        road=road_responses(7),
        seed=99,
        noise=0.4,
        speed_error=0.03,
        extra={"operator_notes": SCRIPT, "firmware": "<b>1.2</b> & co"},
    )
    return [*runs, hostile]


def build_test_report(out: Path) -> Built:
    """The report of :func:`report_campaign` in ``out`` (the suite builds it once, in the
    ``built`` fixture of ``tests/report/conftest.py``)."""
    runs = report_campaign()
    sel = select_best_runs(runs)
    field = analyse_field(runs, sel, settings=FieldSettings(n_resamples=999))
    table4 = ComparisonTable.build(
        "table4",
        "Table 4 - class D, 20 km/h (test values)",
        {
            "passive": {"body_acc": 1.47, "pitch_acc": 1.53, "roll_acc": 0.43},
            "bp-ts": {"body_acc": 1.30, "pitch_acc": 1.40, "roll_acc": 0.30},
            "afsa-bp-ts": {"body_acc": 1.20, "pitch_acc": 1.35, "roll_acc": 0.28},
        },
        paper="table4",
    )
    fig = Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1], [1, 0])
    sim_fig = FigureBlock.from_figure("fig8", fig, title="Fig. 8 (test)", caption="a line")
    sections = field_report_sections(
        runs, sel, field, simulation_tables=[table4], simulation_figures=[sim_fig]
    )
    panels = runs_section(runs, sel, field)
    sections += [panels] if panels is not None else []
    prov = collect_provenance(
        runs=runs,
        parameters={"field settings": field.settings},
        seeds={"campaign": 7, "field statistics": 0},
        command=["fieldkit", "report", "store", "--out", str(out)],
    )
    paths = build_report(sections, out, provenance=prov, title="Test report")
    return Built(paths, runs, sel, field, sections, prov, paths.html.read_text("utf-8"))
