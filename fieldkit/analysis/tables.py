"""Comparison tables: fieldkit's numbers beside the paper's, in the form of Tables 3, 4 and 6.

A :class:`ComparisonTable` has one row per controller (or training method, or observer
signal), one column group per metric with its unit, fieldkit's value and the paper's value
side by side, the improvement rate against a baseline row, and notes on where and why the
two differ. It renders as a DataFrame (:meth:`~ComparisonTable.to_pandas`), CSV, escaped
HTML and a stable text form (:meth:`~ComparisonTable.to_text`, also ``str()``).

The paper's published numbers live in :mod:`fieldkit.core.paper`. They are reference values
shown beside fieldkit's and are never used to compute anything.
"""

from __future__ import annotations

import html
import io
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import pandas as pd

from fieldkit.analysis.metrics import improvement_rate
from fieldkit.core.atomic import atomic_write_bytes
from fieldkit.core.errors import AnalysisError, ReportError
from fieldkit.core.paper import PaperTable, paper_table


@dataclass(frozen=True)
class MetricSpec:
    """One metric column of a comparison table."""

    key: str
    """Machine name, e.g. ``"body_acc"``."""
    label: str
    """Column heading, e.g. ``"Sprung mass acceleration"``."""
    unit: str
    """Unit of the value, e.g. ``"m/s^2"`` (``"%"`` for rates)."""
    statistic: str = "RMS"
    """What the value is: ``"RMS"``, ``"ptp"``, ``"error rate"``, ``"Er"`` ..."""
    improvement: bool = True
    """Whether an improvement rate against the baseline row is shown for it."""
    decimals: int | None = None
    """Decimals shown (default: 3 for values, 1 for rates and ``%`` values)."""


def _metric_head(m: MetricSpec) -> str:
    """Column heading of a metric: label, statistic (when there is one) and unit."""
    return " ".join(part for part in (m.label, m.statistic) if part) + f" [{m.unit}]"


BODY_METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("body_acc", "Sprung mass acceleration", "m/s^2"),
    MetricSpec("pitch_acc", "Pitch angle acceleration", "rad/s^2"),
    MetricSpec("roll_acc", "Roll angle acceleration", "rad/s^2"),
)
"""Table 6's (and Table 4's) three RMS metrics."""


def _frozen(d: Mapping[str, Mapping[str, float]]) -> Mapping[str, Mapping[str, float]]:
    return MappingProxyType({k: MappingProxyType(dict(v)) for k, v in d.items()})


def paper_rate_inconsistencies(key: str, *, tolerance_pct: float = 0.1) -> list[str]:
    """Printed improvement rates of a paper table that do not follow from its printed values.

    A rate is inconsistent when it differs from ``(passive - active) / passive x 100`` of
    the printed values by more than ``tolerance_pct`` (the rates are printed to 0.1 %, the
    values to three decimals). Four of the paper's 18 rates fail this: Table 3 AFSA-BP&T-S
    roll (50.4 % printed, 47.0 % from the values), Table 4 BP&T-S and AFSA-BP&T-S body
    (19.9 / 28.5 printed, 18.9 / 27.5 from the values) and Table 6 BP&T-S pitch (9.5 printed,
    9.9 from the values). fieldkit shows the paper's numbers as printed and says so.
    """
    ref = paper_table(key)
    base = ref.values.get("passive")
    out = []
    for row, per in ref.improvement_pct.items():
        for metric, rate in per.items():
            if base is None or metric not in base or metric not in ref.values.get(row, {}):
                continue
            p, a = base[metric], ref.values[row][metric]
            implied = (p - a) / p * 100.0
            if abs(rate - implied) > tolerance_pct:
                out.append(
                    f"paper {ref.source}, {row} {metric}: the printed rate {rate:.1f} % does not "
                    f"follow from the printed values ({implied:.1f} %); shown as printed"
                )
    return out


def _fmt(value: float | None, unit: str, decimals: int | None = None) -> str:
    if value is None or not math.isfinite(value):
        return "-"
    if decimals is not None:
        return f"{value:.{decimals}f}"
    if unit == "%":
        return f"{value:.1f}"
    return f"{value:.3f}" if abs(value) < 100 else f"{value:.1f}"


FORMULA_PREFIXES = ("=", "+", "-", "@", "\t", "\r")
"""First characters with which a spreadsheet reads a CSV cell as a formula (OWASP, "CSV
injection")."""


def _csv_safe_cell(value: object) -> object:
    """``value`` with a single quote in front when it is a string a spreadsheet would run as
    a formula; numbers, and strings that are plain numbers (``"-1.5"``), are left as they are.
    """
    if not isinstance(value, str) or not value.startswith(FORMULA_PREFIXES):
        return value
    try:
        float(value)
    except ValueError:
        return "'" + value
    return value


def csv_safe(frame: pd.DataFrame) -> pd.DataFrame:
    """A copy of ``frame`` fit to write as CSV for a spreadsheet: every string cell, column
    label and index label that begins like a formula (:data:`FORMULA_PREFIXES`) gets a single
    quote in front. Strings in reports come from recordings (run ids, controller names,
    operator notes), which a hostile file controls; numeric columns are untouched."""
    out = frame.copy()
    for col in out.columns:
        if not pd.api.types.is_numeric_dtype(out[col].dtype):
            out[col] = out[col].map(_csv_safe_cell)
    out = out.rename(columns=_csv_safe_cell, index=_csv_safe_cell)
    out.index.names = [_csv_safe_cell(n) for n in out.index.names]
    out.columns.names = [_csv_safe_cell(n) for n in out.columns.names]
    return out


@dataclass(frozen=True)
class ComparisonTable:
    """fieldkit's values beside the paper's, one row per controller.

    Build with :meth:`build`; the improvement rates are computed from fieldkit's values,
    never from the paper's.
    """

    name: str
    """File stem for ``tables/<name>.csv`` (e.g. ``"table6"``)."""
    title: str
    metrics: tuple[MetricSpec, ...]
    rows: tuple[str, ...]
    """Row keys in order (controller registry names)."""
    values: Mapping[str, Mapping[str, float]]
    """Row -> metric key -> fieldkit's value [metric unit]."""
    improvement_pct: Mapping[str, Mapping[str, float]]
    """Row -> metric key -> fieldkit's improvement rate against the baseline [%]."""
    paper: PaperTable | None = None
    baseline: str | None = None
    row_labels: Mapping[str, str] = field(default_factory=dict)
    """Row key -> display name (default: the key)."""
    notes: tuple[str, ...] = ()
    """Where field and simulation (or fieldkit and the paper) differ, and why."""
    caption: str = ""

    @classmethod
    def build(
        cls,
        name: str,
        title: str,
        values: Mapping[str, Mapping[str, float]],
        *,
        metrics: Sequence[MetricSpec] = BODY_METRICS,
        baseline: str | None = "passive",
        paper: PaperTable | str | None = None,
        rows: Sequence[str] | None = None,
        row_labels: Mapping[str, str] | None = None,
        notes: Sequence[str] = (),
        caption: str = "",
    ) -> ComparisonTable:
        """A table from fieldkit's values; improvement rates against ``baseline`` [%].

        Parameters
        ----------
        name, title
            File stem and heading.
        values
            Row -> metric key -> value (rows may lack a metric: shown as ``-``).
        metrics
            Metric columns.
        baseline
            Row the improvement rates refer to (None: no rates).
        paper
            The paper's numbers (a :data:`fieldkit.core.paper.PAPER_VALUES` key or a
            :class:`PaperTable`).
        rows
            Row order (default: the order of ``values``).
        row_labels, notes, caption
            Display names, notes, caption.
        """
        order = tuple(rows) if rows is not None else tuple(values)
        missing = [r for r in order if r not in values]
        if missing:
            raise AnalysisError(f"table {name!r}: no values for row(s) {missing}")
        if baseline is not None and baseline not in values:
            raise AnalysisError(
                f"table {name!r}: the baseline row {baseline!r} is missing; rows: {list(values)}"
            )
        imp: dict[str, dict[str, float]] = {}
        if baseline is not None:
            for r in order:
                if r == baseline:
                    continue
                imp[r] = {}
                for m in metrics:
                    b, a = values[baseline].get(m.key), values[r].get(m.key)
                    if m.improvement and b is not None and a is not None:
                        imp[r][m.key] = improvement_rate(b, a)
        ref = paper_table(paper) if isinstance(paper, str) else paper
        all_notes = list(notes)
        if isinstance(paper, str):
            all_notes += paper_rate_inconsistencies(paper)
        return cls(
            name=name,
            title=title,
            metrics=tuple(metrics),
            rows=order,
            values=_frozen(values),
            improvement_pct=_frozen(imp),
            paper=ref,
            baseline=baseline,
            row_labels=dict(row_labels or {}),
            notes=tuple(all_notes),
            caption=caption,
        )

    def with_notes(self, notes: Sequence[str]) -> ComparisonTable:
        """A copy with ``notes`` appended."""
        return ComparisonTable(
            self.name,
            self.title,
            self.metrics,
            self.rows,
            self.values,
            self.improvement_pct,
            self.paper,
            self.baseline,
            self.row_labels,
            (*self.notes, *notes),
            self.caption,
        )

    def label(self, row: str) -> str:
        """Display name of a row."""
        return self.row_labels.get(row, row)

    def _text(self, m: MetricSpec, value: float | None, unit: str) -> str:
        return _fmt(value, unit, m.decimals if unit == m.unit else None)

    def _cells(self, row: str, m: MetricSpec) -> list[tuple[str, float | None, str]]:
        """(column heading, value, unit) of one metric group of one row."""
        head = _metric_head(m)
        paper_v = self.paper.values.get(row, {}).get(m.key) if self.paper else None
        out = [(f"{head} fieldkit", self.values[row].get(m.key), m.unit)]
        if self.paper is not None:
            out.append((f"{head} paper", paper_v, m.unit))
        if self.baseline is not None and m.improvement:
            imp = self.improvement_pct.get(row, {}).get(m.key)
            out.append((f"{m.label} improvement [%] fieldkit", imp, "%"))
            if self.paper is not None:
                p_imp = self.paper.improvement_pct.get(row, {}).get(m.key)
                out.append((f"{m.label} improvement [%] paper", p_imp, "%"))
        return out

    def to_pandas(self) -> pd.DataFrame:
        """Rows = controllers (display names), flat columns ``<metric> <stat> [unit]
        fieldkit`` / ``... paper`` / ``<metric> improvement [%] fieldkit`` / ``... paper``;
        NaN where a value does not exist (the baseline's improvement, a missing paper row)."""
        records = []
        for r in self.rows:
            rec: dict[str, float] = {}
            for m in self.metrics:
                for head, v, _ in self._cells(r, m):
                    rec[head] = math.nan if v is None else float(v)
            records.append(rec)
        df = pd.DataFrame(records, index=pd.Index([self.label(r) for r in self.rows]))
        df.index.name = "controller"
        df.attrs["title"] = self.title
        df.attrs["notes"] = list(self.notes)
        return df

    def to_csv(self, path: str | Path) -> Path:
        """Write :meth:`to_pandas` as CSV (atomically); returns the path."""
        out = Path(path)
        buf = io.StringIO()
        csv_safe(self.to_pandas()).to_csv(buf, float_format="%.6g", lineterminator="\n")
        try:
            atomic_write_bytes(out, buf.getvalue().encode("utf-8"))
        except OSError as err:
            raise ReportError(f"cannot write table {str(out)!r}: {err}") from err
        return out

    def to_html(self) -> str:
        """An HTML ``<table>`` (every string escaped), metric groups under spanning heads."""
        e = html.escape
        first = self.rows[0]
        groups = [(m, self._cells(first, m)) for m in self.metrics]
        head1 = "".join(
            f'<th colspan="{len(cells)}">{e(_metric_head(m))}</th>' for m, cells in groups
        )
        sub = []
        for _, cells in groups:
            for head, _, unit in cells:
                who = "paper" if head.endswith(" paper") else "fieldkit"
                kind = "impr. [%] " if unit == "%" and " improvement " in head else ""
                sub.append(f'<th class="{who}">{e(kind)}{e(who)}</th>')
        body = []
        for r in self.rows:
            tds = []
            for m in self.metrics:
                for head, v, unit in self._cells(r, m):
                    cls = "paper" if head.endswith(" paper") else "fieldkit"
                    tds.append(f'<td class="num {cls}">{e(self._text(m, v, unit))}</td>')
            body.append(f"<tr><th>{e(self.label(r))}</th>{''.join(tds)}</tr>")
        caption = e(self.title + (f" ({self.caption})" if self.caption else ""))
        notes = "".join(f"<li>{e(n)}</li>" for n in self.notes)
        src = f'<p class="source">Paper: {e(self.paper.source)}' if self.paper else ""
        if self.paper is not None and self.paper.note:
            src += f" - {e(self.paper.note)}"
        src += "</p>" if self.paper else ""
        return (
            f'<table class="comparison" id="{e(self.name)}"><caption>{caption}</caption>'
            f'<thead><tr><th rowspan="2">controller</th>{head1}</tr><tr>{"".join(sub)}</tr>'
            f"</thead><tbody>{''.join(body)}</tbody></table>{src}"
            + (f'<ul class="notes">{notes}</ul>' if notes else "")
        )

    def to_text(self) -> str:
        """Stable fixed-width text form (same table, same characters)."""
        cols = [head for m in self.metrics for head, _, _ in self._cells(self.rows[0], m)]
        cells = [
            [self._text(m, v, unit) for m in self.metrics for _, v, unit in self._cells(r, m)]
            for r in self.rows
        ]
        labels = [self.label(r) for r in self.rows]
        w0 = max(len("controller"), *(len(x) for x in labels))
        widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
        lines = [self.title, ""]
        lines.append(
            "  ".join(
                ["controller".ljust(w0), *(c.rjust(w) for c, w in zip(cols, widths, strict=True))]
            )
        )
        for lab, row in zip(labels, cells, strict=True):
            lines.append(
                "  ".join([lab.ljust(w0), *(v.rjust(w) for v, w in zip(row, widths, strict=True))])
            )
        if self.paper is not None:
            lines.append(
                f"paper: {self.paper.source}" + (f" - {self.paper.note}" if self.paper.note else "")
            )
        lines += [f"note: {n}" for n in self.notes]
        return "\n".join(lines)

    def __str__(self) -> str:
        return self.to_text()


def field_vs_simulation_notes(
    field_table: ComparisonTable, sim_table: ComparisonTable
) -> list[str]:
    """Notes comparing the improvement rates of a field table with a simulation table.

    For each controller and metric both tables hold: whether the direction of the
    improvement agrees and by how many percentage points the field falls short or exceeds,
    followed by the reasons the two are expected to differ.
    """
    out: list[str] = []
    for r in field_table.rows:
        for m in field_table.metrics:
            f = field_table.improvement_pct.get(r, {}).get(m.key)
            s = sim_table.improvement_pct.get(r, {}).get(m.key)
            if f is None or s is None:
                continue
            agree = (f > 0) == (s > 0)
            out.append(
                f"{field_table.label(r)}, {m.label.lower()}: field {f:.1f} % vs simulation "
                f"({sim_table.title}) {s:.1f} %; direction {'agrees' if agree else 'DISAGREES'}, "
                f"difference {f - s:+.1f} points"
            )
    if out:
        out.extend(SIMULATION_FIELD_REASONS)
    return out


SIMULATION_FIELD_REASONS: tuple[str, ...] = (
    (
        "Why field and simulation differ: the simulation studies excite the plant with a "
        "generated class-D road at 20 km/h (Table 4) or an obstacle (Table 3). The field "
        "section is another road at 15 km/h: to reproduce the paper's field ratios (pitch/"
        "body far below the simulation's) fieldkit's synthetic section adds a narrow-band "
        "ripple worn into the wheel tracks at a third of the wheelbase to the random surface "
        "(fieldkit/campaign/section.py). That ripple lies near the heave mode and within the "
        "valve's flow capacity, so active control removes more of it than of a broadband "
        "road; on a real section the split between ripple and broadband roughness is "
        "measured, not chosen."
    ),
    (
        "Every table states its actuator model: the valve (Table 5: 60 L/min, 0-24 V, "
        "30 ms spool lag) bounds what any controller can do; the ideal force actuator, which "
        "the paper's simulation appears to assume, does not (compare the -ideal tables and "
        "their control effort)."
    ),
    (
        "Table 6 is one best-matched run per controller; one 50 s run scatters by 3-4 % in "
        "RMS, so the all-runs means and their confidence intervals are the firmer comparison."
    ),
)
"""The reasons field and simulation results differ, shown under every such comparison."""


PTP_METRICS: tuple[MetricSpec, ...] = tuple(
    MetricSpec(m.key, m.label, m.unit, "ptp") for m in BODY_METRICS
)
"""Table 3's three peak-to-peak metrics."""


def _actuator_note(actuator: str) -> list[str]:
    return [f"Actuator model: {actuator}"] if actuator else []


def table3_comparison(
    ptp_values: Mapping[str, Mapping[str, float]],
    *,
    actuator: str,
    notes: Sequence[str] = (),
    row_labels: Mapping[str, str] | None = None,
) -> ComparisonTable:
    """Table 3 (obstacle, ptp of the first 10 s) beside the paper's.

    ``ptp_values``: controller -> ``body_acc``/``pitch_acc``/``roll_acc`` -> ptp
    [m/s^2, rad/s^2]; ``actuator`` states the actuator model (every result table does).
    """
    return ComparisonTable.build(
        "table3",
        "Table 3 - obstacle, peak-to-peak of the first 10 s",
        ptp_values,
        metrics=PTP_METRICS,
        paper="table3",
        row_labels=row_labels,
        notes=[*_actuator_note(actuator), *notes],
    )


def table4_comparison(
    rms_values: Mapping[str, Mapping[str, float]],
    *,
    actuator: str,
    notes: Sequence[str] = (),
    row_labels: Mapping[str, str] | None = None,
) -> ComparisonTable:
    """Table 4 (class-D road, 20 km/h, RMS) beside the paper's (see :func:`table3_comparison`)."""
    return ComparisonTable.build(
        "table4",
        "Table 4 - class D road at 20 km/h, RMS",
        rms_values,
        metrics=BODY_METRICS,
        paper="table4",
        row_labels=row_labels,
        notes=[*_actuator_note(actuator), *notes],
    )


def fig8_comparison(
    final_error_pct: Mapping[str, float], *, target: str, notes: Sequence[str] = ()
) -> ComparisonTable:
    """Fig. 8's final FNN training error rates [%] by method beside the paper's.

    ``target`` states what the error rate is measured against (the paper never defines the
    FNN's training target: ``docs/paper-readings.md``), shown as a note.
    """
    return ComparisonTable.build(
        "fig8",
        "Fig. 8 - final FNN training error rate",
        {k: {"error_rate": v} for k, v in final_error_pct.items()},
        metrics=(MetricSpec("error_rate", "Training error", "%", "rate", False, 1),),
        baseline=None,
        paper="fig8",
        notes=[f"Error rate against: {target}", *notes],
    )


def fig5_comparison(er_pct: Mapping[str, float], *, notes: Sequence[str] = ()) -> ComparisonTable:
    """The observer tracking index Er of Eq. (9) [%] (rows ``sprung``, ``unsprung``) beside
    Fig. 5's 79.22 / 81.62 %."""
    return ComparisonTable.build(
        "fig5",
        "Fig. 5 - Kalman observer tracking index Er, Eq. (9)",
        {k: {"er": v} for k, v in er_pct.items()},
        metrics=(MetricSpec("er", "Tracking index", "%", "Er", False, 2),),
        baseline=None,
        paper="fig5",
        row_labels={"sprung": "sprung mass velocity", "unsprung": "unsprung mass velocity"},
        notes=notes,
    )
