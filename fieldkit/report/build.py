"""Build the report: out_dir/report.html, out_dir/report.pdf and out_dir/tables/*.csv.

* :func:`build_report` writes any list of :class:`~fieldkit.report.html.Section` objects
  plus the provenance section: one self-contained HTML file, a PDF with the same content
  and one CSV per table. Every file is written atomically (temporary file + ``os.replace``).
* :func:`field_report_sections` makes the standard sections of a campaign report from the
  selection and the field results: summary (the answer first), field results, simulation
  studies (optional inputs), comfort (ISO 2631-1) and data quality.
* :func:`report_from_runs` does everything from runs (or a run store): selection, field
  results, sections, provenance and the files.
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from fieldkit.analysis.exposure import DEFAULT_WORKING_DAY_H
from fieldkit.analysis.field import CONTROLLER_LABELS, FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.selection import (
    COMPONENTS,
    SelectionCriteria,
    SelectionResult,
    SelectionWeights,
    select_best_runs,
)
from fieldkit.analysis.spectra import Spectrum, WelchSettings, welch_psd
from fieldkit.analysis.tables import (
    ComparisonTable,
    csv_safe,
    field_vs_simulation_notes,
)
from fieldkit.core.atomic import atomic_write_bytes
from fieldkit.core.errors import FieldkitError, ReportError
from fieldkit.core.paper import paper_table
from fieldkit.core.run import Run
from fieldkit.report.exposure import exposure_section
from fieldkit.report.figures import (
    attenuation_bars,
    field_comparison,
    improvement_intervals,
    psd_comparison,
)
from fieldkit.report.html import FigureBlock, Section, TableBlock, provenance_section, render_html
from fieldkit.report.interactive import attenuation_chart, psd_chart, time_history_chart
from fieldkit.report.pdf import write_pdf
from fieldkit.report.printing import (
    checks_summary,
    inputs_summary,
    quality_summary,
    run_metrics_summary,
    selection_summary,
    summarised,
)
from fieldkit.report.provenance import Provenance, collect_provenance
from fieldkit.report.runs import runs_section
from fieldkit.report.summary import plan_block, summary_section
from fieldkit.store.runstore import runs_from_store

if TYPE_CHECKING:
    from fieldkit.checks.identify import IdentifiedVehicle
    from fieldkit.core.executor import Executor
    from fieldkit.plant.field import FieldEffects
    from fieldkit.plant.params import PlantParams
    from fieldkit.store import RunStore

_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


@dataclass(frozen=True)
class ReportPaths:
    """What :func:`build_report` wrote."""

    out_dir: Path
    html: Path
    pdf: Path
    tables: tuple[Path, ...]
    """One CSV per table, ``out_dir/tables/<name>.csv``."""
    pdf_engine: str
    """``"weasyprint"`` or ``"matplotlib"`` (see :mod:`fieldkit.report.pdf`)."""


def _write_text(path: Path, text: str) -> None:
    try:
        atomic_write_bytes(path, text.encode("utf-8"))
    except OSError as err:
        raise ReportError(f"cannot write {str(path)!r}: {err}; check the output directory") from err


def build_report(
    sections: Sequence[Section],
    out_dir: str | Path,
    *,
    provenance: Provenance,
    title: str = "fieldkit report",
    subtitle: str = "",
    pdf_engine: str | None = None,
) -> ReportPaths:
    """Write ``report.html``, ``report.pdf`` and ``tables/*.csv`` under ``out_dir``.

    Parameters
    ----------
    sections
        The report's sections in order (a provenance section is appended).
    out_dir
        Output directory (created if missing).
    provenance
        Versions, inputs, parameters and seeds (:func:`collect_provenance`).
    title, subtitle
        Report heading.
    pdf_engine
        ``"weasyprint"``, ``"matplotlib"`` or None (WeasyPrint when it is installed).
    """
    out = Path(out_dir)
    html = render_html(sections, title=title, subtitle=subtitle, provenance=provenance)
    prov_sec = provenance_section(provenance)
    # the PDF pins the recordings by one hash over theirs; the CSV and HTML list every file
    prov_sec = dataclasses.replace(
        prov_sec,
        tables=tuple(
            summarised(t, inputs_summary) if t.name == "provenance_inputs" else t
            for t in prov_sec.tables
        ),
    )
    every = [*sections, prov_sec]
    names: list[str] = []
    table_paths = []
    for sec in every:
        for t in sec.tables:
            if not _NAME.match(t.name) or t.name in names:
                raise ReportError(
                    f"table name {t.name!r} must be unique and use only letters, digits, "
                    f"'_' and '-' (it names tables/{t.name}.csv)"
                )
            names.append(t.name)
            buf = io.StringIO()
            csv_safe(t.frame).to_csv(buf, index=False, float_format="%.6g", lineterminator="\n")
            path = out / "tables" / f"{t.name}.csv"
            _write_text(path, buf.getvalue())
            table_paths.append(path)
    html_path = out / "report.html"
    _write_text(html_path, html)
    pdf_path = out / "report.pdf"
    engine = write_pdf(
        pdf_path, html=html, sections=every, title=title, subtitle=subtitle, engine=pdf_engine
    )
    return ReportPaths(out, html_path, pdf_path, tuple(table_paths), engine)


# --- the standard sections of a campaign report ---------------------------------------


def _label(ctrl: str) -> str:
    return CONTROLLER_LABELS.get(ctrl, ctrl)


def _selection_table(sel: SelectionResult) -> pd.DataFrame:
    t = sel.to_pandas()
    cols = ["run_id", "controller", "status", "rank", "total"]
    cols += [f"score_{c}" for c in COMPONENTS]
    cols += ["speed_mean_mps", "speed_std_mps", "oil_temperature_start_degc", "similarity_r"]
    cols += ["reason"]
    return t[cols].rename(
        columns={
            "speed_mean_mps": "speed mean [m/s]",
            "speed_std_mps": "speed std [m/s]",
            "oil_temperature_start_degc": "oil T start [degC]",
            "similarity_r": "median r [-]",
            **{f"score_{c}": c.replace("_", " ") for c in COMPONENTS},
        }
    )


def _quality_table(runs: Sequence[Run], sel: SelectionResult) -> pd.DataFrame:
    status = sel.to_pandas().set_index("run_id")
    rows = []
    for r in sorted(runs, key=lambda x: x.meta.run_id):
        m = r.meta
        flags = "; ".join(
            f"{q.severity} {q.code}" + (f" [{q.channel}]" if q.channel else "") + f": {q.message}"
            for q in r.quality
        )
        rows.append(
            {
                "run_id": m.run_id,
                "controller": m.controller,
                "usable": r.usable,
                "flags": flags or "none",
                "selection": status.at[m.run_id, "status"] if m.run_id in status.index else "-",
                "reason": status.at[m.run_id, "reason"] if m.run_id in status.index else "",
                "source_file": m.source_file,
                "metadata": json.dumps(dict(m.extra), sort_keys=True, default=str),
            }
        )
    return pd.DataFrame(rows)


def _statistics_table(field: FieldResults) -> pd.DataFrame:
    df = field.statistics()
    if df.empty:
        return df
    keep = [
        "metric",
        "baseline",
        "controller",
        "n_baseline",
        "n_controller",
        "mean_baseline",
        "std_baseline",
        "mean_controller",
        "std_controller",
        "improvement_pct",
        "improvement_ci_low_pct",
        "improvement_ci_high_pct",
        "p_welch",
        "p_permutation",
        "hedges_g",
        "hedges_g_ci_low",
        "hedges_g_ci_high",
        "test",
        "p",
        "p_min",
        "ci_method",
        "decision",
        "significant",
    ]
    return df[keep]


def _aligned_runs(
    by_id: Mapping[str, Run], selection: SelectionResult, field: FieldResults
) -> dict[str, pd.DataFrame]:
    """The best-matched runs for Fig. 14, each active run's time shifted onto the baseline
    run's road position: ``t - lag / mean speed`` with the selection's lag [m]."""
    base = field.selected[field.settings.baseline]
    out = {}
    for c, rid in field.selected.items():
        df = by_id[rid].data
        if rid != base:
            lag_m = selection.offset_to(rid, base)
            v = float(df["speed"].mean())
            if lag_m == lag_m and v > 0:  # NaN lag: too little overlap, leave as recorded
                df = df.assign(t=df["t"] - lag_m / v)
        out[c] = df
    return out


def field_report_sections(
    runs: Sequence[Run],
    selection: SelectionResult,
    field: FieldResults,
    *,
    simulation_tables: Sequence[ComparisonTable] = (),
    simulation_figures: Sequence[FigureBlock] = (),
    welch: WelchSettings | None = None,
    working_day_h: float = DEFAULT_WORKING_DAY_H,
) -> list[Section]:
    """Summary, field results, simulation studies, comfort and data quality sections.

    Parameters
    ----------
    runs
        All runs of the campaign (the excluded ones appear under data quality).
    selection, field
        :func:`select_best_runs` and :func:`analyse_field` results for these runs.
    simulation_tables, simulation_figures
        Tables 3, 4, Fig. 8 and Fig. 5 tables and figures from the simulation studies
        (optional; a table named ``table4`` is compared with the field's improvements).
    welch
        PSD settings of the spectra (default :class:`WelchSettings`).
    working_day_h
        Hours of driving per day behind the operator's daily exposure A(8) [h].
    """
    by_id = {r.meta.run_id: r for r in runs}
    t6 = field.table6()
    t6_all = field.all_runs_table()
    sim4 = next((t for t in simulation_tables if t.name == "table4"), None)
    compare_notes = field_vs_simulation_notes(t6_all, sim4) if sim4 is not None else []
    # summary: the answer first (page one)
    sections = [summary_section(runs, selection, field, compare_notes=compare_notes)]
    # field results
    fig_runs = _aligned_runs(by_id, selection, field)
    order: list[str] = [c for c in ("afsa-bp-ts", "bp-ts") if c in fig_runs]
    order += [c for c in fig_runs if c not in order and c != field.settings.baseline]
    figures: list[FigureBlock] = []
    if order:
        figures.append(
            FigureBlock.from_figure(
                "fig14",
                field_comparison(fig_runs, baseline=field.settings.baseline, controllers=order),
                title="Fig. 14 - best-matched runs against passive",
                caption="Each panel: one active controller's best-matched run against the "
                "passive one; legend RMS over the run. The active runs' time axes are shifted "
                "by the selection's distance lag / mean speed so the curves line up on the "
                "road.",
                chart=time_history_chart(fig_runs, order=[field.settings.baseline, *order]),
            )
        )
    ws = welch or WelchSettings()
    spectra: dict[str, dict[str, Spectrum]] = {}
    for m in field.settings.metrics:
        spectra[m.key] = {}
        for c, rid in field.selected.items():
            run = by_id[rid]
            x = run.channel(m.key).to_numpy(dtype=float)
            spectra[m.key][c] = welch_psd(x[pd.notna(x)], run.fs_hz, ws, channel=m.key, unit=m.unit)
    figures.append(
        FigureBlock.from_figure(
            "psd",
            psd_comparison(spectra),
            title="PSD of the best-matched runs (as Figs. 9b, 10b/d)",
            caption="; ".join(
                sorted({sp.describe() for per in spectra.values() for sp in per.values()})
            ),
            chart=psd_chart(spectra),
        )
    )
    imp = pd.DataFrame(
        {c: {m.label: t6.improvement_pct[c][m.key] for m in t6.metrics} for c in order}
    )
    ref = pd.DataFrame(
        {
            c: {m.label: paper_table("table6").improvement_pct[c][m.key] for m in t6.metrics}
            for c in order
            if c in paper_table("table6").improvement_pct
        }
    )
    if not imp.empty:
        figures.append(
            FigureBlock.from_figure(
                "attenuation",
                attenuation_bars(
                    imp,
                    reference_pct=ref if not ref.empty else None,
                    **improvement_intervals(
                        field.statistics(), {m.key: m.label for m in t6.metrics}, order
                    ),
                ),
                title="Improvement rate against passive (Fig. 11 layout)",
                caption="Printed figure: bars are the best-matched runs (Table 6), diamonds "
                "with whiskers beside them the all-runs mean improvement and its 95 % CI, open "
                "circles the paper's Table 6. Interactive chart: bars are the all-runs mean "
                "with its 95 % CI, diamonds the best-matched runs, open circles the paper.",
                chart=attenuation_chart(
                    field, controllers=order, best_pct=imp, reference_pct=None if ref.empty else ref
                ),
            )
        )
    sel_tables = (
        summarised(
            TableBlock.from_frame(
                "selection_scores",
                _selection_table(selection),
                title="Run selection: every component score and the weighted total",
                caption="Scores in [0, 1]; total = weighted mean; rank within controller, ties "
                "broken by run id; excluded runs show the reason.",
                wide=True,
                run_column="run_id",
            ),
            selection_summary,
        ),
        TableBlock.from_frame(
            "selection_weights",
            selection.weights_table(),
            title="Selection weights and score definitions",
        ),
    )
    sections.append(
        Section(
            "field",
            "Field results",
            paragraphs=(
                (
                    "Table 6 takes one best-matched run per controller, as the paper does. The "
                    "all-runs table and the statistics use every run that passed the selection's "
                    "gates; improvement = (passive - controller) / passive x 100 %, positive = "
                    "better; CIs by bootstrap (BCa, percentile where BCa is undefined; "
                    "indicative below 10 runs per group); significance decided by a two-sided "
                    "permutation test, Welch's t-test shown beside it; effect size Hedges' g. "
                    "The trial plan gives the runs per controller a next trial needs."
                ),
            ),
            tables=(
                TableBlock.from_comparison(t6),
                TableBlock.from_comparison(t6_all.with_notes(compare_notes)),
                TableBlock.from_frame(
                    "statistics",
                    _statistics_table(field),
                    title="Controller comparisons over all valid runs (RMS)",
                    caption="The permutation test (two-sided) decides; p_min is the smallest p "
                    "it can reach with these run counts, so a comparison whose p_min is not "
                    "below alpha reads 'n too small'. Welch's p is shown beside it. "
                    "hedges_g: effect size of passive - controller with its noncentral-t CI.",
                    wide=True,
                    key_columns=("metric", "baseline", "controller"),
                ),
                *((plan,) if (plan := plan_block(field)) is not None else ()),
                summarised(
                    TableBlock.from_frame(
                        "run_metrics",
                        field.runs,
                        title="Per-run metrics (valid runs)",
                        wide=True,
                        run_column="run_id",
                    ),
                    run_metrics_summary,
                ),
                *sel_tables,
            ),
            figures=tuple(figures),
        )
    )
    # simulation studies
    sim_par = (
        (
            (
                "Simulation study tables and figures as given to the report; each states its "
                "actuator model and road."
            ),
        )
        if simulation_tables or simulation_figures
        else (
            (
                "No simulation study was given to this report (run the simulation studies and "
                "pass their tables to include Tables 3, 4, Fig. 8 and Fig. 5)."
            ),
        )
    )
    sections.append(
        Section(
            "simulation",
            "Simulation studies",
            paragraphs=sim_par,
            tables=tuple(TableBlock.from_comparison(t) for t in simulation_tables),
            figures=tuple(simulation_figures),
        )
    )
    sections.append(
        Section(
            "comfort",
            "Comfort (ISO 2631-1)",
            paragraphs=(
                (
                    "Frequency-weighted RMS a_w, vibration dose value VDV and maximum transient "
                    "vibration value MTVV (1 s running RMS) per ISO 2631-1: Wk on the vertical "
                    "body acceleration [m/s^2], We on pitch and roll angular acceleration "
                    "[rad/s^2]; VDV in the signal's unit x s^0.25."
                ),
            ),
            tables=(
                TableBlock.from_frame(
                    "comfort", field.comfort_table(), title="ISO 2631-1 per controller", wide=True
                ),
            ),
        )
    )
    exposure = exposure_section(runs, field, working_day_h=working_day_h)
    if exposure is not None:
        sections.append(exposure)
    sections.append(
        Section(
            "quality",
            "Data quality",
            paragraphs=(
                (
                    "Every run of the campaign with its quality flags and what the selection did "
                    "with it. Runs with an error flag are not usable and are excluded."
                ),
            ),
            tables=(
                summarised(
                    TableBlock.from_frame(
                        "data_quality",
                        _quality_table(runs, selection),
                        title="Runs and flags",
                        wide=True,
                        run_column="run_id",
                    ),
                    quality_summary,
                ),
            ),
        )
    )
    return sections


OBSERVER_TARGET_PCT = 90.0
"""Er [%] below which the PDF lists a run's sprung or unsprung velocity estimate."""


def _observer_detail_tables(detail: pd.DataFrame) -> tuple[TableBlock, ...]:
    """The observer's Er per controller and estimated quantity (mean over runs, worst run's
    worst corner) and per run, quantity and corner; none without ground truth."""
    if detail.empty:
        return ()
    velocity = detail[detail["quantity"].isin(["sprung velocity", "unsprung velocity"])]
    low = velocity[velocity["er_pct"] < OBSERVER_TARGET_PCT]
    worst = velocity.nsmallest(3, "er_pct")
    er = [c for c in detail.columns if c.startswith("er_") or c.endswith("_er_pct")]
    grouped = detail.groupby(["controller", "quantity"], sort=False)
    by_ctrl = grouped[er].mean()
    by_ctrl["er_min_pct"] = grouped["er_min_pct"].min()
    by_ctrl.insert(0, "n_runs", grouped.size())
    by_ctrl = by_ctrl.reset_index().rename(
        columns={
            "er_min_pct": "er_worst_pct",
            "body_band_er_pct": "er_body_band_pct",
            "wheel_band_er_pct": "er_wheel_band_pct",
        }
    )
    # printed: the per-run rows below target, narrow enough for portrait (the run id names
    # the controller; the corners are in the CSV and the HTML)
    short = ["run", "quantity", "er_pct", "er_min_pct", "body_band_er_pct", "wheel_band_er_pct"]
    printed = (low if not low.empty else worst)[[c for c in short if c in detail.columns]]
    by_ctrl_printed = by_ctrl[by_ctrl["quantity"].isin(["sprung velocity", "unsprung velocity"])]
    return (
        TableBlock.from_frame(
            "observer_by_controller",
            by_ctrl,
            title="Observer tracking index Er per controller and estimated quantity",
            caption="Er [%] of Eq. (9): er_pct mean over the controller's runs and corners; "
            "er_worst_pct the worst corner of any run; er_fl .. er_rr each corner's mean over "
            "the runs; band-limited Er in the body band 0.5-4 Hz and the wheel-hop band "
            "5-15 Hz.",
            float_format="{:.1f}",
            wide=True,
            key_columns=("controller", "quantity"),
            print_frame=by_ctrl_printed,
            print_note="Printed: the sprung and unsprung velocity; every estimated quantity "
            "in tables/observer_by_controller.csv and the HTML.",
        ),
        TableBlock.from_frame(
            "observer_detail",
            detail,
            title="Observer tracking index Er per run, quantity and corner",
            float_format="{:.1f}",
            wide=True,
            run_column="run",
            print_frame=printed,
            print_note=(
                f"{len(low)} run-quantity pairs of the sprung and unsprung velocity below "
                f"{OBSERVER_TARGET_PCT:.0f} % (printed"
                + (")" if not low.empty else "; none, so the three lowest are printed)")
                + "; every row in tables/observer_detail.csv and the HTML."
            ),
        ),
    )


OBSERVER_EFFECTS: tuple[str, ...] = (
    "payload",
    "pump_shortfall",
    "valve_deadband",
    "valve_latency",
    "seal_friction",
    "seal_viscous",
)
"""Identified field effects the observer's plant carries (the seal friction as a strut force
the chamber pressures do not see). The tyres' stiffness is left at the design model's:
with a stiffer tyre the extended Kalman filter of the passive runs diverges
(docs/field.md)."""


def _design_plant(runs: Sequence[Run]) -> PlantParams:
    """The design model the runs' controllers were built on (their ``sprayer`` preset)."""
    from fieldkit.plant.params import get_preset

    presets = {str(r.meta.extra.get("sprayer", "paper")) for r in runs}
    return get_preset(presets.pop() if len(presets) == 1 else "paper")


def _identified(
    runs: Iterable[Run] | RunStore, campaign: str | None, executor: Executor | None
) -> IdentifiedVehicle | None:
    """The field effects identified from a store's runs (None for runs held in memory,
    or when the identification fails: the report says so in the gap section)."""
    from fieldkit.checks.identify import identify_effects
    from fieldkit.store import RunStore

    if not isinstance(runs, RunStore):
        return None
    held = runs_from_store(runs, campaign)
    try:
        return identify_effects(
            runs, _design_plant(held), run_ids=[r.meta.run_id for r in held], executor=executor
        )
    except FieldkitError:
        return None


def checks_section(
    runs: Sequence[Run],
    sel: SelectionResult,
    *,
    campaign_dir: str | Path | None = None,
    executor: Executor | None = None,
    store: RunStore | None = None,
    vehicle: FieldEffects | None = None,
) -> Section:
    """The observer, open-loop replay and closed-loop replay of every run
    (:mod:`fieldkit.checks.run_checks`) as a report section; the observer's plant carries
    the field effects ``vehicle`` identified from the recordings (None: the design model)."""
    from fieldkit.checks.run_checks import run_checks

    actuators = {str(r.meta.extra.get("actuator", "valve")) for r in runs}
    actuator = actuators.pop() if len(actuators) == 1 else "valve"
    found = run_checks(
        runs,
        sel.selected,
        actuator=actuator,
        campaign_dir=Path(campaign_dir) if campaign_dir is not None else None,
        executor=executor,
        store=store,
        vehicle=vehicle,
    )
    return Section(
        "checks",
        "Observer and controller replay",
        paragraphs=(
            (
                "Observer: per run the best one its sensors support (column 'observer'): the "
                "extended Kalman filter on the Eq. (1) strut and the valve's oil charging where "
                "the pressures and another strut sensor group are usable, else the linear "
                "Kalman filter (Sec. 2.2.1); offline, the sprung velocity below 4 Hz from the "
                "integrated strut-top accelerometer (docs/control.md). With ground truth, Er of "
                "Eq. (9) per corner and quantity, and band-limited (0.5-4 Hz, 5-15 Hz); the "
                "first second of each run left out."
            ),
            (
                "Open-loop replay: each active run's recorded sensor streams fed through the "
                "controller it was logged with, through the same valve driver, compared with the "
                "logged valve commands (means over the four corners; lag = logged behind "
                "replayed)."
            ),
            (
                f"Closed-loop replay: the road reconstructed under the best-matched passive run "
                f"from its strut pressures, deflections and accelerations; every controller "
                f"replayed over it through the plant (actuator model: {actuator}); predicted "
                f"improvement beside the measured one of the best-matched runs."
            ),
        ),
        tables=(
            summarised(
                TableBlock.from_frame(
                    "observer",
                    found.observer,
                    title="Kalman observer per run",
                    wide=True,
                    run_column="run",
                ),
                checks_summary,
            ),
            *_observer_detail_tables(found.observer_detail),
            summarised(
                TableBlock.from_frame(
                    "replay_open_loop",
                    found.replay,
                    title="Open-loop replay per run",
                    wide=True,
                    run_column="run",
                ),
                checks_summary,
            ),
            TableBlock.from_frame(
                "replay_closed_loop",
                found.closed_loop,
                title="Closed-loop replay over the reconstructed road",
                index=True,
                wide=True,
            ),
        ),
    )


def report_from_runs(
    runs: Iterable[Run] | RunStore,
    out_dir: str | Path,
    *,
    campaign: str | None = None,
    simulation_tables: Sequence[ComparisonTable] = (),
    simulation_figures: Sequence[FigureBlock] = (),
    weights: SelectionWeights | None = None,
    criteria: SelectionCriteria | None = None,
    settings: FieldSettings | None = None,
    files: Iterable[str | Path | tuple[str | Path, str]] = (),
    parameters: Mapping[str, object] | None = None,
    seeds: Mapping[str, int] | None = None,
    command: Sequence[str] | None = None,
    title: str = "fieldkit field test report",
    pdf_engine: str | None = None,
    checks: bool = True,
    campaign_dir: str | Path | None = None,
    executor: Executor | None = None,
    welch: WelchSettings | None = None,
    progress: bool | None = None,
    working_day_h: float = DEFAULT_WORKING_DAY_H,
) -> ReportPaths:
    """Select, analyse and write the campaign report (see :func:`build_report`).

    Parameters
    ----------
    runs
        The campaign's runs, or a :class:`~fieldkit.store.RunStore` (all its runs of
        ``campaign``).
    out_dir
        Output directory.
    simulation_tables, simulation_figures
        Optional simulation-study results.
    weights, criteria, settings
        Selection and field-analysis settings (recorded in the provenance).
    files, parameters, seeds, command
        Extra provenance: input files to hash, parameters, seeds, command line.
    checks
        Add the observer / replay section (:func:`checks_section`).
    campaign_dir
        The campaign directory, whose ``manifest.json`` points at ground truth when the
        campaign is synthetic (for the observer's Er).
    executor
        Where the per-run observer and replay checks run
        (:class:`~fieldkit.core.executor.Executor`; needs ``runs`` to be a store); None: in
        this process.
    welch
        PSD settings of the spectra (default :class:`WelchSettings`, which shortens the
        segment for runs shorter than it).
    progress
        Show the stage in a progress bar on stderr; None: when stderr is a terminal.
    working_day_h
        Hours of driving per day behind the operator's daily exposure A(8) [h].
    """
    from fieldkit.core.progress import stage_progress
    from fieldkit.store import RunStore

    stages = ["runs", "selection", "field analysis", "figures"]
    stages += ["field effects", "observer and replay checks", "field gap"] if checks else []
    stages += ["provenance", "HTML and PDF"]
    with stage_progress(stages, "report", enabled=progress) as step:
        step("runs")
        if isinstance(runs, RunStore):
            all_runs = runs_from_store(runs, campaign)
            files = [*files, (runs.catalog.path, "catalog")]
        else:
            all_runs = [r for r in runs if campaign is None or r.meta.campaign == campaign]
        if not all_runs:
            raise ReportError(
                f"report: no runs{f' of campaign {campaign!r}' if campaign else ''} to analyse"
            )
        w, c, s = (
            weights or SelectionWeights(),
            criteria or SelectionCriteria(),
            settings or FieldSettings(),
        )
        step("selection")
        sel = select_best_runs(all_runs, weights=w, criteria=c)
        step("field analysis")
        field = analyse_field(all_runs, sel, settings=s)
        step("figures")
        sections = field_report_sections(
            all_runs,
            sel,
            field,
            simulation_tables=simulation_tables,
            simulation_figures=simulation_figures,
            welch=welch,
            working_day_h=working_day_h,
        )
        checked = None
        if checks:
            step("field effects")
            identified = _identified(runs, campaign, executor)
            step("observer and replay checks")
            checked = checks_section(
                all_runs,
                sel,
                campaign_dir=campaign_dir,
                executor=executor,
                store=runs if isinstance(runs, RunStore) else None,
                vehicle=None if identified is None else identified.field_effects(OBSERVER_EFFECTS),
            )
            sections.insert(2, checked)
            step("field gap")
            if isinstance(runs, RunStore) and identified is not None:
                from fieldkit.report.gap import gap_section

                try:
                    sections.insert(
                        3,
                        gap_section(
                            runs,
                            _design_plant(all_runs),
                            executor=executor,
                            identified=identified,
                            campaign=campaign,
                        ),
                    )
                except FieldkitError as err:
                    sections.insert(
                        3,
                        Section(
                            "gap",
                            "Why the field differs from the simulation",
                            paragraphs=(f"The gap analysis could not be made: {err}",),
                        ),
                    )
        panels = runs_section(all_runs, sel, field, checks=checked)
        if panels is not None:
            sections.append(panels)
        step("provenance")
        prov = collect_provenance(
            files=files,
            runs=all_runs,
            parameters={
                "selection weights": w,
                "selection criteria": c,
                "field settings": s,
                "PSD settings": welch or WelchSettings(),
                "working day behind A(8) [h]": working_day_h,
                **(parameters or {}),
            },
            seeds={"field statistics": s.seed, **(seeds or {})},
            command=command,
        )
        campaigns = sorted({r.meta.campaign for r in all_runs})
        step("HTML and PDF")
        return build_report(
            sections,
            out_dir,
            provenance=prov,
            title=title,
            subtitle=f"campaign {', '.join(campaigns)}: {len(all_runs)} runs, "
            f"{len(sel.candidates)} valid",
            pdf_engine=pdf_engine,
        )
