"""The report as one self-contained, interactive HTML file.

A report is a sequence of :class:`Section` objects, each holding paragraphs, tables
(:class:`TableBlock`), figures (:class:`FigureBlock`) and, for the runs section, one
:class:`RunPanel` per run. :func:`render_html` renders them with the Jinja2 template
``templates/report.html.j2``:

* autoescape is on, so every string (run ids, operator notes, controller names - anything
  that came from a recording) is escaped; the only pre-rendered HTML inserted as it is are
  the tables, which :meth:`TableBlock.from_frame` (pandas, ``escape=True``) and
  :meth:`fieldkit.analysis.tables.ComparisonTable.to_html` build with every cell escaped
  (run id cells of a table with :attr:`TableBlock.run_column` become links to the panels);
* charts (:mod:`fieldkit.report.interactive`) are JSON in ``<script type="application/json">``
  elements (``<``, ``>``, ``&`` escaped, so no string closes them), drawn by the Plotly.js
  bundle inlined once; a figure with a chart keeps its PNG for print and for a browser
  without script; a run panel's chart is drawn when the panel is opened;
* sorting and filtering of tables and opening of panels on ``#run-...`` links are a small
  script of ours (``templates/report.js``), the style sheet is inline
  (``templates/report.css``, with a print style sheet): no file or network reference, so the
  file works offline.

See ``docs/report.md`` (interactive HTML).
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from importlib import resources
from typing import TYPE_CHECKING, Any

import jinja2
import pandas as pd
from markupsafe import Markup

from fieldkit.analysis.tables import ComparisonTable
from fieldkit.core.errors import ReportError
from fieldkit.report.interactive import chart_json
from fieldkit.report.provenance import Provenance
from fieldkit.report.style import figure_style

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FIGURE_DPI = 150
"""Resolution of embedded PNG figures [dots per inch]: a figure of the print text width,
6.9 in, is 1035 px wide."""


@dataclass(frozen=True)
class FigureBlock:
    """A figure as PNG bytes, with its title and caption."""

    name: str
    """Identifier (also the anchor in the HTML)."""
    title: str
    caption: str
    png: bytes
    """The static figure (the PDF, and the HTML where there is no chart)."""
    chart: Mapping[str, Any] | None = None
    """The interactive version for the HTML: a Plotly figure as JSON-ready ``{"data": [...],
    "layout": {...}}`` (:mod:`fieldkit.report.interactive`); None: the PNG is shown."""
    printed: bool = True
    """False: the HTML shows it, the PDF names it under its section instead."""

    @classmethod
    def from_figure(
        cls,
        name: str,
        fig: Figure,
        *,
        title: str,
        caption: str = "",
        dpi: int = FIGURE_DPI,
        chart: Mapping[str, Any] | None = None,
        printed: bool = True,
    ) -> FigureBlock:
        """Render a matplotlib figure to PNG (no timestamp or software metadata); ``chart``:
        its interactive version for the HTML (:mod:`fieldkit.report.interactive`)."""
        buf = io.BytesIO()
        try:
            with figure_style():
                fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        except (ValueError, RuntimeError) as err:
            raise ReportError(f"figure {name!r}: cannot render it to PNG: {err}") from err
        return cls(name, title, caption, buf.getvalue(), chart, printed)

    @property
    def data_url(self) -> str:
        """``data:image/png;base64,...``"""
        return "data:image/png;base64," + base64.b64encode(self.png).decode("ascii")


@dataclass(frozen=True)
class TableBlock:
    """A table: its escaped HTML, and the frame written to ``tables/<name>.csv``."""

    name: str
    """File stem of the CSV (letters, digits, ``_``, ``-``)."""
    title: str
    caption: str
    html: str
    """Escaped HTML of the table."""
    frame: pd.DataFrame
    text: str = ""
    """Stable text form (PDF fallback)."""
    wide: bool = False
    """Set in a smaller font (many columns)."""
    print_frame: pd.DataFrame | None = None
    """What the PDF prints instead of :attr:`frame` (a per-run table's summary: counts,
    flagged runs only); None: the whole table. The CSV and the HTML keep the whole table."""
    print_note: str = ""
    """Said under the PDF's summary, e.g. where the full table is."""
    key_columns: tuple[str, ...] = ()
    """Columns repeated in every part when the PDF splits a table too wide for the page."""
    run_column: str | None = None
    """Column holding run ids: the HTML links each to the run's panel (``#run-<id>``)."""

    @classmethod
    def from_frame(
        cls,
        name: str,
        frame: pd.DataFrame,
        *,
        title: str,
        caption: str = "",
        float_format: str = "{:.4g}",
        index: bool = False,
        wide: bool = False,
        print_frame: pd.DataFrame | None = None,
        print_note: str = "",
        key_columns: Sequence[str] = (),
        run_column: str | None = None,
    ) -> TableBlock:
        """A table from a DataFrame; every cell and heading is escaped (``print_frame``,
        ``print_note``, ``key_columns``, ``run_column``: the fields of the same names)."""
        html_out = frame.to_html(
            index=index,
            escape=True,
            na_rep="-",
            float_format=float_format.format,
            border=0,
            classes="data wide" if wide else "data",
        )
        text = frame.to_string(index=index, na_rep="-", float_format=float_format.format)
        if run_column is not None and run_column not in frame.columns:
            raise ReportError(
                f"table {name!r}: run_column {run_column!r} is not one of its columns "
                f"{list(frame.columns)}"
            )
        return cls(
            name,
            title,
            caption,
            html_out,
            frame,
            text,
            wide,
            print_frame=print_frame,
            print_note=print_note,
            key_columns=tuple(key_columns),
            run_column=run_column,
        )

    @classmethod
    def from_comparison(cls, table: ComparisonTable, *, caption: str = "") -> TableBlock:
        """A table from a :class:`ComparisonTable` (fieldkit's values beside the paper's)."""
        return cls(
            table.name,
            table.title,
            caption or table.caption,
            table.to_html(),
            table.to_pandas().reset_index(),
            table.to_text(),
            wide=True,
        )


@dataclass(frozen=True)
class Section:
    """One section of the report."""

    key: str
    """Anchor id (``summary``, ``field``, ``simulation``, ``comfort``, ``quality``,
    ``provenance``)."""
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[TableBlock, ...] = ()
    figures: tuple[FigureBlock, ...] = ()
    bullets: tuple[str, ...] = ()
    """Short findings shown as a list after the paragraphs."""
    lead: tuple[str, ...] = ()
    """Verdict lines shown first and large (page one's answer)."""
    runs: tuple[RunPanel, ...] = ()
    """One panel per run (the HTML only; the PDF prints none)."""
    html_only: bool = False
    """Left out of the PDF (its tables are still written as CSV)."""


@dataclass(frozen=True)
class RunPanel:
    """One run's panel in the HTML: its traces, flags, selection scores and replay check."""

    run_id: str
    controller: str
    usable: bool
    summary: Mapping[str, Any]
    """Short facts shown as a definition list (status, rank, speed [m/s], ...)."""
    flags: tuple[str, ...] = ()
    """Quality flags, one line each (``"error code [channel]: message"``)."""
    scores: Mapping[str, float] = field(default_factory=dict)
    """Selection component scores and total, each in [0, 1]."""
    replay: Mapping[str, Any] = field(default_factory=dict)
    """Observer / open-loop replay figures of this run (empty when not checked)."""
    chart: Mapping[str, Any] | None = None
    """Plotly figure of the run's traces (decimated for size)."""

    @property
    def anchor(self) -> str:
        """HTML id of the panel: ``run-`` and the run id with every character outside
        ``[A-Za-z0-9_-]`` replaced by ``-``."""
        return "run-" + re.sub(r"[^A-Za-z0-9_-]", "-", self.run_id)


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("fieldkit.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


@cache
def _asset(name: str) -> str:
    """A file of ``fieldkit/report/templates`` (the report's script and style sheet)."""
    return (resources.files("fieldkit.report") / "templates" / name).read_text("utf-8")


@cache
def plotly_js() -> str:
    """The Plotly.js bundle of the installed ``plotly`` package (inlined once per report)."""
    try:
        from plotly.offline import get_plotlyjs
    except ImportError as err:
        raise ReportError(
            f"the HTML report's charts need the plotly package ({err}); pip install plotly"
        ) from err
    js = str(get_plotlyjs())
    if "</script" in js.lower():
        raise ReportError("the installed Plotly.js bundle holds '</script'; it cannot be inlined")
    return js


def provenance_section(prov: Provenance) -> Section:
    """The provenance section: versions, parameters, seeds, command, inputs with hashes."""
    return Section(
        "provenance",
        "Provenance",
        paragraphs=(
            (
                "Everything that determines the numbers above. The report records no wall-clock "
                "time, so the same inputs, parameters and seeds give the same file."
            ),
        ),
        tables=(
            TableBlock.from_frame(
                "provenance",
                prov.summary_frame(),
                title="Software, parameters and seeds",
                wide=True,
            ),
            TableBlock.from_frame(
                "provenance_inputs",
                prov.inputs_frame(),
                title="Input files and SHA-256 hashes",
                wide=True,
            ),
        ),
    )


def _fmt(value: object) -> str:
    """A panel value as text: floats to 4 significant digits, NaN and None as ``-``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "-" if not math.isfinite(value) else f"{value:.4g}"
    return str(value)


_ROW = re.compile(r"<tr\b[^>]*>(.*?)</tr>", re.S)
_CELL = re.compile(r"<(t[hd])\b([^>]*)>(.*?)</\1>", re.S)


def link_run_cells(table_html: str, column: str, anchors: Mapping[str, str]) -> str:
    """``table_html`` with each cell of the column headed ``column`` that holds a run id of
    ``anchors`` (run id -> panel id) wrapped in a link to ``#<panel id>``; the table is one of
    :meth:`TableBlock.from_frame` (one header row, escaped cells). Unknown ids stay text."""
    head, sep, body = table_html.partition("<tbody>")
    if not sep:
        return table_html
    rows = _ROW.findall(head)
    heads = [html.unescape(c[2]).strip() for c in _CELL.findall(rows[0])] if rows else []
    if column not in heads:
        raise ReportError(
            f"table column {column!r} (run_column) is not a heading of the table; headings: {heads}"
        )
    pos = heads.index(column)

    def cell(m: re.Match[str]) -> str:
        cells = list(_CELL.finditer(m.group(1)))
        if len(cells) != len(heads):
            return m.group(0)
        c = cells[pos]
        anchor = anchors.get(html.unescape(c.group(3)).strip())
        if anchor is None:
            return m.group(0)
        inner = f'<a class="run-link" href="#{anchor}">{c.group(3)}</a>'
        row = m.group(1)
        new = row[: c.start(3)] + inner + row[c.end(3) :]
        return m.group(0).replace(row, new, 1)

    return head + sep + _ROW.sub(cell, body)


def panel_anchors(sections: Sequence[Section]) -> dict[str, str]:
    """Run id -> HTML id of its panel (:attr:`RunPanel.anchor`; a run whose anchor another
    run already took gets ``-2``, ``-3`` ... appended, so every id is unique)."""
    out: dict[str, str] = {}
    taken: set[str] = set()
    for s in sections:
        for p in s.runs:
            if p.run_id in out:
                raise ReportError(f"run panels: run {p.run_id!r} has two panels")
            a, n = p.anchor, 2
            while a in taken:
                a, n = f"{p.anchor}-{n}", n + 1
            out[p.run_id] = a
            taken.add(a)
    return out


def _mapping_view(m: Mapping[str, Any]) -> list[dict[str, Any]]:
    """A panel's facts as rows: a nested mapping becomes a group with its own rows."""
    rows: list[dict[str, Any]] = []
    for k, v in m.items():
        if isinstance(v, Mapping):
            rows.append({"key": str(k), "group": [(str(a), _fmt(b)) for a, b in v.items()]})
        else:
            rows.append({"key": str(k), "value": _fmt(v)})
    return rows


def render_html(
    sections: Sequence[Section], *, title: str, subtitle: str = "", provenance: Provenance
) -> str:
    """The report as one HTML document (see the module docstring).

    Parameters
    ----------
    sections
        Sections in order; the provenance section is appended.
    title, subtitle
        Heading of the report.
    provenance
        What the numbers came from.
    """
    keys = [s.key for s in sections]
    if len(set(keys)) != len(keys) or "provenance" in keys:
        raise ReportError(
            f"report sections need unique keys other than 'provenance' (added last); got {keys}"
        )
    allsec = [*sections, provenance_section(provenance)]
    anchors = panel_anchors(allsec)
    charts: list[dict[str, Any]] = []

    def chart_ref(fig: Mapping[str, Any] | None, prefix: str) -> str | None:
        if fig is None:
            return None
        ref = f"chart-data-{len(charts) + 1}"
        charts.append({"id": ref, "json": Markup(chart_json(fig)), "kind": prefix})
        return ref

    view = []
    for s in allsec:
        tables = []
        for t in s.tables:
            body = t.html
            if t.run_column is not None and anchors:
                try:
                    body = link_run_cells(body, t.run_column, anchors)
                except ReportError as err:
                    raise ReportError(f"table {t.name!r}: {err}") from err
            # tables are escaped cell by cell by their builders (see the module docstring)
            tables.append(
                {
                    "name": t.name,
                    "title": t.title,
                    "caption": t.caption,
                    "html": Markup(body),
                    "wide": t.wide,
                    "rows": len(t.frame),
                }
            )
        figures = [
            {
                "name": f.name,
                "title": f.title,
                "caption": f.caption,
                "src": f.data_url,
                "chart": chart_ref(f.chart, "figure"),
            }
            for f in s.figures
        ]
        panels = [
            {
                "anchor": anchors[p.run_id],
                "run_id": p.run_id,
                "controller": p.controller,
                "usable": p.usable,
                "summary": _mapping_view(p.summary),
                "flags": p.flags,
                "scores": [(k, _fmt(v), _bar(v)) for k, v in p.scores.items()],
                "replay": _mapping_view(p.replay),
                "chart": chart_ref(p.chart, "panel"),
            }
            for p in s.runs
        ]
        view.append(
            {
                "key": s.key,
                "title": s.title,
                "lead": s.lead,
                "paragraphs": s.paragraphs,
                "bullets": s.bullets,
                "tables": tables,
                "figures": figures,
                "runs": panels,
            }
        )
    try:
        template = _environment().get_template("report.html.j2")
        return template.render(
            title=title,
            subtitle=subtitle,
            sections=view,
            charts=charts,
            version=provenance.fieldkit_version,
            style=Markup(_asset("report.css")),
            script=Markup(_asset("report.js")),
            plotly=Markup(plotly_js()) if charts else "",
        )
    except jinja2.TemplateError as err:
        raise ReportError(f"report template: {err}") from err


def _bar(value: object) -> int:
    """Width [%] of a score's bar (a score in [0, 1]; 0 when it is not a number)."""
    if isinstance(value, int | float) and math.isfinite(value):
        return round(100 * min(max(float(value), 0.0), 1.0))
    return 0
