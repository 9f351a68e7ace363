"""The report as one self-contained HTML file.

A report is a sequence of :class:`Section` objects, each holding paragraphs, tables
(:class:`TableBlock`) and figures (:class:`FigureBlock`). :func:`render_html` renders them
with the Jinja2 template ``templates/report.html.j2``:

* autoescape is on, so every string (run ids, operator notes, controller names - anything
  that came from a recording) is escaped; the only pre-rendered HTML inserted as it is are
  the tables, which :meth:`TableBlock.from_frame` (pandas, ``escape=True``) and
  :meth:`fieldkit.analysis.tables.ComparisonTable.to_html` build with every cell escaped;
* figures are embedded as base64 PNG ``data:`` URLs and the style sheet is inline: no file
  or network reference, so the file works offline and in a PDF renderer;
* no script: nothing runs when it is opened.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import jinja2
import pandas as pd
from markupsafe import Markup

from fieldkit.analysis.tables import ComparisonTable
from fieldkit.core.errors import ReportError
from fieldkit.report.provenance import Provenance
from fieldkit.report.style import figure_style

if TYPE_CHECKING:
    from matplotlib.figure import Figure

FIGURE_DPI = 150
"""Resolution of embedded PNG figures [dots per inch] (a 7.2 in figure is 1080 px wide)."""


@dataclass(frozen=True)
class FigureBlock:
    """A figure as PNG bytes, with its title and caption."""

    name: str
    """Identifier (also the anchor in the HTML)."""
    title: str
    caption: str
    png: bytes

    @classmethod
    def from_figure(
        cls, name: str, fig: Figure, *, title: str, caption: str = "", dpi: int = FIGURE_DPI
    ) -> FigureBlock:
        """Render a matplotlib figure to PNG (no timestamp or software metadata)."""
        buf = io.BytesIO()
        try:
            with figure_style():
                fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
        except (ValueError, RuntimeError) as err:
            raise ReportError(f"figure {name!r}: cannot render it to PNG: {err}") from err
        return cls(name, title, caption, buf.getvalue())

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
    ) -> TableBlock:
        """A table from a DataFrame; every cell and heading is escaped."""
        html_out = frame.to_html(
            index=index,
            escape=True,
            na_rep="-",
            float_format=float_format.format,
            border=0,
            classes="data wide" if wide else "data",
        )
        text = frame.to_string(index=index, na_rep="-", float_format=float_format.format)
        return cls(name, title, caption, html_out, frame, text, wide)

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


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("fieldkit.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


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
    view = [
        {
            "key": s.key,
            "title": s.title,
            "paragraphs": s.paragraphs,
            "bullets": s.bullets,
            # tables are escaped cell by cell by their builders (see the module docstring)
            "tables": [
                {
                    "name": t.name,
                    "title": t.title,
                    "caption": t.caption,
                    "html": Markup(t.html),
                    "wide": t.wide,
                }
                for t in s.tables
            ],
            "figures": [
                {"name": f.name, "title": f.title, "caption": f.caption, "src": f.data_url}
                for f in s.figures
            ],
        }
        for s in allsec
    ]
    try:
        template = _environment().get_template("report.html.j2")
        return template.render(
            title=title, subtitle=subtitle, sections=view, version=provenance.fieldkit_version
        )
    except jinja2.TemplateError as err:
        raise ReportError(f"report template: {err}") from err
