"""The report as printed: the PDF's own HTML, built from the sections.

The PDF is what a test engineer prints and hands on, so it is laid out for A4 rather than
copied from the interactive HTML (see ``docs/report.md``, PDF):

* a table with one row per run prints its :attr:`~fieldkit.report.html.TableBlock.print_frame`
  (a summary: counts, statistics per controller, the flagged runs only) and its
  ``print_note``; the CSV and the HTML keep every row. The summary builders are here:
  :func:`per_run_summary`, :func:`run_metrics_summary`, :func:`checks_summary`,
  :func:`selection_summary`, :func:`quality_summary`, :func:`inputs_summary`, attached with
  :func:`summarised`; a per-run table without a print frame is summarised all the same;
* no table is cut: each column's width is estimated from its longest header and cell at the
  print font size (DejaVu Sans metrics); a table too wide for portrait goes on a landscape
  page, and one too wide for landscape is split into column groups, each repeating the key
  columns (:func:`plan_columns`);
* sections with ``html_only`` are left out; the summary's ``lead`` verdict lines open page
  one, with the summary's figures right under them;
* figures print at their own size (the PNG's pixels over its dpi), at most the text width.

Every string is escaped (Jinja2 autoescape, :func:`markupsafe.escape` for table cells); the
only pre-rendered HTML inserted as it is are comparison tables, which
:meth:`fieldkit.analysis.tables.ComparisonTable.to_html` escapes cell by cell.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from html.parser import HTMLParser
from pathlib import PurePath
from typing import TYPE_CHECKING, Any, Literal

import jinja2
import numpy as np
import pandas as pd
from markupsafe import Markup, escape

from fieldkit.core.errors import ReportError
from fieldkit.report.html import FIGURE_DPI, FigureBlock, Section, TableBlock
from fieldkit.report.style import TEXT_WIDTH_IN

if TYPE_CHECKING:
    from PIL.ImageFont import FreeTypeFont

MM_PER_IN = 25.4
PT_PER_IN = 72.0
A4_MM = (210.0, 297.0)
"""A4 width and height [mm] (portrait)."""
SIDE_MARGIN_MM = (A4_MM[0] - TEXT_WIDTH_IN * MM_PER_IN) / 2
"""Left and right page margin [mm]: the text is as wide as a full-width figure."""
TOP_MARGIN_MM = 15.0
"""Top page margin [mm]."""
BOTTOM_MARGIN_MM = 17.0
"""Bottom page margin [mm] (holds the page number)."""
PORTRAIT_TEXT_PT = TEXT_WIDTH_IN * PT_PER_IN
"""Text width of a portrait page [pt]."""
LANDSCAPE_TEXT_PT = (A4_MM[1] - 2 * SIDE_MARGIN_MM) / MM_PER_IN * PT_PER_IN
"""Text width of a landscape page [pt]."""
BODY_FONT_PT = 9.5
"""Font size of the running text [pt]."""
TABLE_FONT_PT = 7.0
"""Font size of table cells and headings [pt]."""
SMALL_TABLE_FONT_PT = 6.0
"""Font size of a table that fits a page only at it [pt] (before it goes landscape or is
split: a page saved, still readable in print)."""
CELL_PAD_PT = 2.5
"""Horizontal padding of a table cell, each side [pt]."""
CELL_BORDER_PT = 0.5
"""Cell border width [pt]."""
WRAP_WIDTH_PT = 120.0
"""Widest a text cell with spaces is allowed before it wraps [pt]."""
WIDTH_SAFETY = 1.04
"""Factor on every estimated text width: the estimate must not fall short of the layout."""
FLOAT_FORMAT = "{:.4g}"
"""Numbers in printed tables (as :meth:`TableBlock.from_frame`)."""
MISSING = "-"
"""A missing value in a printed table."""

Orientation = Literal["portrait", "landscape"]


# --- text widths and the column plan ---------------------------------------------------


@cache
def _font(bold: bool) -> FreeTypeFont:
    from matplotlib import font_manager
    from PIL import ImageFont

    props = font_manager.FontProperties(family="DejaVu Sans", weight="bold" if bold else "normal")
    return ImageFont.truetype(font_manager.findfont(props, fallback_to_default=True), size=100)


def text_width_pt(text: str, size_pt: float = TABLE_FONT_PT, *, bold: bool = False) -> float:
    """Advance width of ``text`` on one line in DejaVu Sans at ``size_pt`` [pt]."""
    return float(_font(bold).getlength(text)) * size_pt / 100.0 * WIDTH_SAFETY


def cell_width_pt(
    text: str, size_pt: float = TABLE_FONT_PT, *, bold: bool = False, wrap: bool = True
) -> float:
    """Width a cell needs [pt], padding and border included: the whole text on one line,
    or for text with spaces (``wrap``) at most :data:`WRAP_WIDTH_PT` but never less than
    its longest word."""
    full = text_width_pt(text, size_pt, bold=bold)
    if wrap and " " in text.strip() and full > WRAP_WIDTH_PT:
        longest = max(text_width_pt(w, size_pt, bold=bold) for w in text.split())
        full = max(WRAP_WIDTH_PT, longest)
    return full + 2 * CELL_PAD_PT + CELL_BORDER_PT


@dataclass(frozen=True)
class ColumnPlan:
    """How a table is printed: on which page orientation, in which column groups."""

    orientation: Orientation
    parts: tuple[tuple[str, ...], ...]
    """Column groups, each printed as a table of its own (the key columns in every one)."""
    widths_pt: Mapping[str, float]
    """Estimated width of every column [pt]."""
    font_pt: float = TABLE_FONT_PT
    """Font size the widths are for [pt]."""

    def part_width_pt(self, i: int) -> float:
        """Estimated width of part ``i`` [pt]."""
        return sum(self.widths_pt[c] for c in self.parts[i])


def plan_columns(
    widths_pt: Mapping[str, float],
    *,
    key_columns: Sequence[str] = (),
    portrait_pt: float = PORTRAIT_TEXT_PT,
    landscape_pt: float = LANDSCAPE_TEXT_PT,
) -> ColumnPlan:
    """Portrait when the columns fit its text width, else landscape when they fit that,
    else landscape in as few column groups as fit, each the key columns and a run of the
    others in order, the runs about equally wide.

    Parameters
    ----------
    widths_pt
        Column -> width it needs [pt], in table order.
    key_columns
        Columns repeated in every group (the row's identity: controller, metric, ...).
    portrait_pt, landscape_pt
        Text widths of the two orientations [pt].
    """
    cols = list(widths_pt)
    total = sum(widths_pt.values())
    if total <= portrait_pt:
        return ColumnPlan("portrait", (tuple(cols),), dict(widths_pt))
    if total <= landscape_pt:
        return ColumnPlan("landscape", (tuple(cols),), dict(widths_pt))
    unknown = [k for k in key_columns if k not in widths_pt]
    if unknown:
        raise ReportError(f"key column(s) {unknown} are not columns of the table: {cols}")
    keys = [c for c in cols if c in key_columns]
    rest = [c for c in cols if c not in keys]
    room = landscape_pt - sum(widths_pt[k] for k in keys)

    def groups(budget: float) -> list[list[str]]:
        out: list[list[str]] = [[]]
        used = 0.0
        for c in rest:
            if out[-1] and used + widths_pt[c] > budget:
                out.append([])
                used = 0.0
            out[-1].append(c)
            used += widths_pt[c]
        return out

    fewest = len(groups(room))
    # the narrowest budget that still needs no more groups: parts of about equal width
    budget = max(sum(widths_pt[c] for c in rest) / fewest, *(widths_pt[c] for c in rest))
    while len(groups(budget)) > fewest and budget < room:
        budget = min(room, budget + 2.0)
    parts = tuple((*keys, *g) for g in groups(budget))
    return ColumnPlan("landscape", parts, dict(widths_pt))


# --- cells ------------------------------------------------------------------------------


def format_cell(value: object) -> str:
    """A cell as printed: numbers with :data:`FLOAT_FORMAT`, missing values as ``-``."""
    if value is None:
        return MISSING
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return MISSING if math.isnan(float(value)) else FLOAT_FORMAT.format(float(value))
    if value is pd.NaT or (isinstance(value, float) and math.isnan(value)):
        return MISSING
    return str(value)


def printable_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """The frame with a meaningful index (named, or not a plain range) as leading columns
    and every column name a string."""
    df = frame
    if not isinstance(df.index, pd.RangeIndex) or any(n is not None for n in df.index.names):
        df = df.reset_index()
    df = df.copy()
    df.columns = [str(c) for c in df.columns]
    return df


def _numeric(s: pd.Series) -> bool:
    return bool(pd.api.types.is_numeric_dtype(s)) and not pd.api.types.is_bool_dtype(s)


def column_widths(
    cells: pd.DataFrame,
    *,
    size_pt: float = TABLE_FONT_PT,
    nowrap: Iterable[str] = (),
    row_heads: bool = False,
) -> dict[str, float]:
    """Width every column of a frame of cell strings needs [pt]: its header on one line
    (bold, never wrapped) or its widest cell (:func:`cell_width_pt`; ``nowrap`` columns on
    one line; ``row_heads``: the first column's cells bold on one line)."""
    keep = set(nowrap)
    out: dict[str, float] = {}
    for i, c in enumerate(cells.columns):
        head = row_heads and i == 0
        w = cell_width_pt(c, size_pt, bold=True, wrap=False)
        for v in pd.unique(cells[c].to_numpy()):
            w = max(w, cell_width_pt(str(v), size_pt, bold=head, wrap=not head and c not in keep))
        out[c] = w
    return out


def plan_table(
    cells: pd.DataFrame,
    *,
    key_columns: Sequence[str] = (),
    numeric: Sequence[str] = (),
    row_heads: bool = False,
) -> ColumnPlan:
    """The print plan of a frame of cell strings: portrait at :data:`TABLE_FONT_PT`, else
    portrait at :data:`SMALL_TABLE_FONT_PT`, else landscape at either, else split into
    landscape column groups at :data:`TABLE_FONT_PT` (:func:`plan_columns`); ``row_heads``:
    the first column is row headings (bold, one line)."""
    normal = column_widths(cells, size_pt=TABLE_FONT_PT, nowrap=numeric, row_heads=row_heads)
    small = column_widths(cells, size_pt=SMALL_TABLE_FONT_PT, nowrap=numeric, row_heads=row_heads)
    tries: tuple[tuple[Orientation, dict[str, float], float], ...] = (
        ("portrait", normal, TABLE_FONT_PT),
        ("portrait", small, SMALL_TABLE_FONT_PT),
        ("landscape", normal, TABLE_FONT_PT),
        ("landscape", small, SMALL_TABLE_FONT_PT),
    )
    for page, widths, size in tries:
        limit = PORTRAIT_TEXT_PT if page == "portrait" else LANDSCAPE_TEXT_PT
        if sum(widths.values()) <= limit:
            return ColumnPlan(page, (tuple(cells.columns),), widths, size)
    keys = tuple(key_columns) or default_key_columns(cells, normal, numeric=numeric)
    return plan_columns(normal, key_columns=keys)


def default_key_columns(
    frame: pd.DataFrame, widths_pt: Mapping[str, float], *, numeric: Sequence[str] = ()
) -> tuple[str, ...]:
    """The leading text columns (at most three, together at most a third of a landscape
    page): what names a row when a table is split."""
    keys: list[str] = []
    for c in frame.columns:
        if c in numeric or _numeric(frame[c]) or len(keys) == 3:
            break
        if sum(widths_pt[k] for k in keys) + widths_pt[c] > LANDSCAPE_TEXT_PT / 3:
            break
        keys.append(c)
    return tuple(keys)


def table_html(
    cells: pd.DataFrame, numeric: Iterable[str] = (), *, row_heads: bool = False
) -> Markup:
    """An HTML table of cell strings, every heading and cell escaped; ``numeric`` columns
    right-aligned; ``row_heads``: the first column as row headings (``<th>``, not wrapped)."""
    num = set(numeric)
    head = "".join(f"<th>{escape(c)}</th>" for c in cells.columns)
    rows = []
    for rec in cells.itertuples(index=False, name=None):
        tds = "".join(
            f'<th class="row">{escape(v)}</th>'
            if row_heads and i == 0
            else f'<td class="num">{escape(v)}</td>'
            if c in num
            else f"<td>{escape(v)}</td>"
            for i, (c, v) in enumerate(zip(cells.columns, rec, strict=True))
        )
        rows.append(f"<tr>{tds}</tr>")
    return Markup(
        f'<table class="data"><thead><tr>{head}</tr></thead><tbody>{"".join(rows)}</tbody></table>'
    )


# --- pre-rendered (comparison) tables ---------------------------------------------------


class _GridParser(HTMLParser):
    """Header and body cells of the first ``<table>`` of a fragment, with their spans."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[list[tuple[str, int, int, bool]]] = []
        self._depth = 0
        self._cell: list[str] | None = None
        self._span = (1, 1, False)
        self._done = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if self._done:
            return
        if tag == "table":
            self._depth += 1
        elif self._depth == 1 and tag == "tr":
            self.rows.append([])
        elif self._depth == 1 and tag in ("td", "th") and self.rows:
            a = dict(attrs)
            self._cell = []
            self._span = (int(a.get("colspan") or 1), int(a.get("rowspan") or 1), tag == "th")

    def handle_endtag(self, tag: str) -> None:
        if self._done:
            return
        if tag == "table":
            self._depth -= 1
            self._done = self._depth == 0
        elif tag in ("td", "th") and self._cell is not None:
            text = " ".join("".join(self._cell).split())
            self.rows[-1].append((text, *self._span))
            self._cell = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


def html_table_width_pt(fragment: str, *, size_pt: float = TABLE_FONT_PT) -> float:
    """Estimated width [pt] of the first table in an HTML fragment: every column as wide as
    its widest single-column cell, widened where a spanning cell needs more."""
    parser = _GridParser()
    parser.feed(fragment)
    widths: dict[int, float] = {}
    spans: list[tuple[int, int, float]] = []
    taken: dict[tuple[int, int], bool] = {}
    for r, row in enumerate(parser.rows):
        col = 0
        for text, colspan, rowspan, is_th in row:
            while taken.get((r, col)):
                col += 1
            for dr in range(rowspan):
                for dc in range(colspan):
                    taken[(r + dr, col + dc)] = True
            w = cell_width_pt(text, size_pt, bold=is_th, wrap=not is_th)
            if colspan == 1:
                widths[col] = max(widths.get(col, 0.0), w)
            else:
                spans.append((col, colspan, w))
            col += colspan
    for start, n, w in spans:
        have = sum(widths.get(start + i, 0.0) for i in range(n))
        if have < w:
            for i in range(n):
                widths[start + i] = widths.get(start + i, 0.0) + (w - have) / n
    return sum(widths.values())


# --- the printed table ------------------------------------------------------------------


@dataclass(frozen=True)
class PrintedTable:
    """A table block as the PDF prints it."""

    name: str
    title: str
    caption: str
    note: str
    orientation: Orientation
    font_pt: float
    """Font size of the table [pt]."""
    parts: tuple[Markup, ...]
    """One HTML table per column group."""
    headers: tuple[str, ...]
    """Every column heading printed (each once)."""
    summarised: bool
    """True when a summary stands in for the full table."""
    n_rows: int
    """Rows of the full table (the CSV)."""
    short: bool = True
    """Short enough to keep on one page (not broken across pages)."""


AUTO_SUMMARY_ROWS = 25
"""A table without a print frame that has a run-id column, a ``controller`` column and
more rows than this prints as :func:`per_run_summary` (a per-run table nobody summarised)."""
RUN_ID_COLUMNS = ("run_id", "run")
"""Column names of run ids, where :attr:`TableBlock.run_column` is not set."""
SHORT_ROWS = 12
"""A printed table of at most this many rows is kept on one page."""
TRANSPOSE_MAX_ROWS = 12
"""A table of at most this many rows that fits no page width prints transposed when that
fits (one column per row: a comparison of a few controllers with many quantities)."""


def _fits(
    cells: pd.DataFrame, *, nowrap: Iterable[str] = (), row_heads: bool = False
) -> tuple[Orientation, float] | None:
    """The first of portrait or landscape, at the normal or the small font, that the
    unsplit table fits; None: none."""
    pages: tuple[tuple[Orientation, float], ...] = (
        ("portrait", PORTRAIT_TEXT_PT),
        ("landscape", LANDSCAPE_TEXT_PT),
    )
    keep = tuple(nowrap)
    for page, limit in pages:
        for size in (TABLE_FONT_PT, SMALL_TABLE_FONT_PT):
            w = column_widths(cells, size_pt=size, nowrap=keep, row_heads=row_heads)
            if sum(w.values()) <= limit:
                return page, size
    return None


def _transposed(cells: pd.DataFrame, keys: Sequence[str]) -> pd.DataFrame:
    """One row per column of ``cells`` (its heading first), one column per row (headed by
    the row's key cells)."""
    keys = [k for k in keys if k in cells.columns] or [str(cells.columns[0])]
    heads = [" / ".join(str(r[k]) for k in keys) for _, r in cells.iterrows()]
    if len(set(heads)) != len(heads):
        heads = [f"{h} ({i + 1})" for i, h in enumerate(heads)]
    body = cells.drop(columns=keys).T
    body.columns = pd.Index(heads)
    body.insert(0, " / ".join(keys), list(body.index))
    return body.reset_index(drop=True)


def _auto_summary(block: TableBlock) -> PrintSummary | None:
    run = block.run_column or next((c for c in RUN_ID_COLUMNS if c in block.frame.columns), None)
    if run is None or "controller" not in block.frame.columns:
        return None
    if len(block.frame) <= AUTO_SUMMARY_ROWS:
        return None
    return per_run_summary(block.frame, run_column=run)


def printed_table(block: TableBlock) -> PrintedTable:
    """How ``block`` prints (see the module docstring): its print frame, or a summary of a
    per-run table that has none, or the frame; a comparison table as its own HTML when it
    fits a page; on the first of portrait or landscape, normal or small font, that it fits;
    else transposed when it has few rows and that fits; else split (:func:`plan_columns`)."""
    n_rows = len(block.frame)
    note = block.print_note
    keys = tuple(block.key_columns)
    source = block.print_frame
    if source is None and (auto := _auto_summary(block)) is not None:
        source, keys = auto.frame, auto.key_columns
        note = " ".join(x for x in (note, auto.note) if x)
    summarised = source is not None
    if not summarised and 'class="comparison"' in block.html:
        parser = _GridParser()
        parser.feed(block.html)
        heads = tuple(dict.fromkeys(t for row in parser.rows for t, _, _, th in row if th))
        pages: tuple[tuple[Orientation, float], ...] = (
            ("portrait", PORTRAIT_TEXT_PT),
            ("landscape", LANDSCAPE_TEXT_PT),
        )
        for page, limit in pages:
            for size in (TABLE_FONT_PT, SMALL_TABLE_FONT_PT):
                if html_table_width_pt(block.html, size_pt=size) <= limit:
                    return PrintedTable(
                        block.name,
                        block.title,
                        block.caption,
                        note,
                        page,
                        size,
                        (Markup(block.html),),
                        heads,
                        False,
                        n_rows,
                        n_rows <= SHORT_ROWS,
                    )
    frame = printable_frame(source if source is not None else block.frame)
    cells = frame.map(format_cell) if not frame.empty else frame.astype(str)
    numeric = [c for c in frame.columns if _numeric(frame[c])]
    keys = tuple(k for k in keys if k in cells.columns)
    headers = tuple(frame.columns)
    row_heads = bool(len(frame.columns)) and frame.columns[0] == QUANTITY
    if row_heads:  # a per-run summary: the full table's headings head its rows
        headers = (*headers[1:], *map(str, frame[QUANTITY]))
    if (
        not row_heads
        and _fits(cells, nowrap=numeric) is None
        and 0 < len(cells) <= TRANSPOSE_MAX_ROWS
    ):
        tkeys = keys or default_key_columns(cells, column_widths(cells), numeric=numeric)
        flipped = _transposed(cells, tkeys)
        fit = _fits(flipped, row_heads=True)
        if fit is not None:
            return PrintedTable(
                block.name,
                block.title,
                block.caption,
                " ".join(x for x in (note, "Printed transposed: one column per row.") if x),
                fit[0],
                fit[1],
                (table_html(flipped, row_heads=True),),
                headers,
                summarised,
                n_rows,
                len(flipped) <= SHORT_ROWS,
            )
    plan = plan_table(cells, key_columns=keys, numeric=numeric, row_heads=row_heads)
    parts = tuple(
        table_html(
            cells[list(p)],
            numeric or list(cells.columns[1:]) if row_heads else numeric,
            row_heads=row_heads,
        )
        for p in plan.parts
    )
    return PrintedTable(
        block.name,
        block.title,
        block.caption,
        note,
        plan.orientation,
        plan.font_pt,
        parts,
        headers,
        summarised,
        n_rows,
        len(cells) <= SHORT_ROWS,
    )


# --- summaries of per-run tables --------------------------------------------------------


@dataclass(frozen=True)
class PrintSummary:
    """What the PDF prints for a per-run table: a short frame, a note, its key columns."""

    frame: pd.DataFrame
    note: str
    key_columns: tuple[str, ...] = ()


QUANTITY = "quantity"
"""Heading of the first column of :func:`per_run_summary`: the full table's column names."""


def _mean_std(v: pd.Series, n_group: int) -> str:
    if v.empty:
        return MISSING
    text = format_cell(float(v.mean()))
    if len(v) > 1:
        text += " \u00b1 " + format_cell(float(v.std(ddof=1)))
    return text if len(v) == n_group else f"{text} (n = {len(v)})"


def _flagged(value: object) -> bool:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return False
    return str(value).strip().lower() not in ("", "none", "nan", "false")


def _short(text: str, n: int = 90) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[: n - 1] + "\u2026"


def per_run_summary(
    frame: pd.DataFrame,
    *,
    group: str = "controller",
    run_column: str | None = "run_id",
    flag_columns: Sequence[str] = (),
    exclude: Sequence[str] = (),
    what: str = "runs",
) -> PrintSummary:
    """A per-run table as one row per column of it and one column per group: every column
    heading of the full table is kept (as a row heading), and the table stays narrow.

    Cells: a numeric column's mean +- std (ddof = 1) over the group's runs with a value
    (``(n = k)`` added when that is fewer than the group's runs); the run column: the
    number of runs; a flag column: the runs with a non-empty flag; a true/false column: the
    runs where it is true; an ``exclude`` column (an identifier such as a run index): its
    range; any other text column: its number of distinct values. The column headings give
    each group's runs; the note lists the flagged runs with their flags.

    Parameters
    ----------
    frame
        One row per run.
    group
        Column to summarise by (one printed column per value, in order of appearance).
    run_column
        Column of run ids (None: the table has none).
    flag_columns
        Columns whose non-empty cells flag a run (``error``).
    exclude
        Numeric columns that are identifiers, not measurements.
    what
        What a row is, for the note (``"runs"``).
    """
    df = printable_frame(frame)
    if group not in df.columns:
        raise ReportError(f"per-run summary: no column {group!r} in {list(df.columns)}")
    flags = [c for c in flag_columns if c in df.columns]
    groups = list(df.groupby(group, sort=False, dropna=False))
    heads = [f"{g} (n = {len(sub)})" for g, sub in groups]
    rows: list[dict[str, object]] = []
    for c in df.columns:
        if c == group:
            continue
        rec: dict[str, object] = {QUANTITY: c}
        for head, (_, sub) in zip(heads, groups, strict=True):
            col = sub[c]
            if c == run_column:
                cell = f"{col.notna().sum()} {what}"
            elif c in flags:
                cell = f"{sum(_flagged(v) for v in col)} flagged"
            elif pd.api.types.is_bool_dtype(col):
                cell = f"{int(col.sum())} of {len(col)}"
            elif _numeric(col) and c in exclude:
                v = col.dropna()
                cell = f"{format_cell(v.min())}-{format_cell(v.max())}" if len(v) else MISSING
            elif _numeric(col):
                cell = _mean_std(pd.to_numeric(col, errors="coerce").dropna(), len(sub))
            else:
                cell = f"{col.nunique(dropna=True)} distinct"
            rec[head] = cell
        rows.append(rec)
    out = pd.DataFrame(rows, columns=[QUANTITY, *heads])
    notes = [
        (
            f"{len(df)} {what} by {group}: mean \u00b1 std (ddof = 1) of each column over the "
            f"{what} with a value; the {what} one by one are in the CSV and the HTML."
        )
    ]
    for c in flags:
        hit = df[[_flagged(v) for v in df[c]]]
        if hit.empty:
            notes.append(f"No {c}.")
            continue
        ids = hit[run_column] if run_column in hit.columns else hit.index.astype(str)
        listed = "; ".join(f"{i}: {_short(str(v))}" for i, v in zip(ids, hit[c], strict=True))
        notes.append(f"{len(hit)} with {c}: {listed}.")
    return PrintSummary(out, " ".join(notes), (QUANTITY,))


def run_metrics_summary(frame: pd.DataFrame) -> PrintSummary:
    """The per-run metrics (:attr:`fieldkit.analysis.field.FieldResults.runs`) per
    controller: mean +- std of every metric column (``run_index`` is an
    identifier; ``selected``: n = the best-matched run)."""
    return per_run_summary(frame, run_column="run_id", exclude=("run_index",))


def checks_summary(frame: pd.DataFrame) -> PrintSummary:
    """A per-run check table (observer, open-loop replay: ``run``, ``controller``, figures,
    ``error``) per controller, the runs with an error listed."""
    run = "run" if "run" in frame.columns else "run_id"
    return per_run_summary(frame, run_column=run, flag_columns=("error",))


def selection_summary(frame: pd.DataFrame) -> PrintSummary:
    """The selection scores of the best-matched and the excluded runs only (every column
    kept); the candidates ranked below the best-matched run are counted in the note."""
    if "status" not in frame.columns:
        raise ReportError(f"selection summary: no 'status' column in {list(frame.columns)}")
    keep = frame[frame["status"].astype(str) != "candidate"]
    n_cand = int((frame["status"].astype(str) == "candidate").sum())
    by = (
        frame.groupby("controller", sort=False)["status"].size()
        if "controller" in frame.columns
        else pd.Series(dtype=int)
    )
    per = ", ".join(f"{c} {n}" for c, n in by.items())
    note = (
        f"{len(frame)} runs scored ({per}); printed: the best-matched run per controller and "
        f"every excluded run with its reason. The {n_cand} other candidates and their ranks: "
        "tables/selection_scores.csv and the HTML."
    )
    keys = tuple(c for c in ("run_id",) if c in frame.columns)
    return PrintSummary(keep.reset_index(drop=True), note, keys)


_FLAG = re.compile(r"(?:^|; )(error|warning|info) ([A-Za-z0-9_.-]+)")


def flag_counts(flags: Iterable[str]) -> pd.DataFrame:
    """Counts of quality flags by severity and code from flag lists of the form
    ``"severity code [channel]: message; ..."`` (the data-quality table's ``flags``)."""
    found = [m.groups() for f in flags for m in _FLAG.finditer(str(f))]
    df = pd.DataFrame(found, columns=["severity", "code"])
    if df.empty:
        return pd.DataFrame(columns=["severity", "code", "flags"])
    out = df.value_counts(sort=False).rename("flags").reset_index()
    order = {"error": 0, "warning": 1, "info": 2}
    return out.sort_values(
        ["severity", "code"], key=lambda s: s.map(order) if s.name == "severity" else s
    ).reset_index(drop=True)


def _short_metadata(text: object, limit: int = 160) -> str:
    """Top-level text and number items of a run's metadata JSON, each at most 40
    characters, together at most ``limit``."""
    try:
        meta = json.loads(str(text))
    except ValueError:
        return _short(str(text), limit)
    if not isinstance(meta, dict):
        return _short(str(text), limit)
    items = [
        f"{k}={_short(str(v), 40)}"
        for k, v in meta.items()
        if isinstance(v, str | int | float | bool) and k != "section"
    ]
    return _short("; ".join(items), limit)


def quality_summary(frame: pd.DataFrame) -> PrintSummary:
    """The data-quality listing as the runs with an error flag, not usable or excluded by
    the selection, their metadata shortened and source paths cut to the file name; the note
    counts every flag by severity and code and names the runs whose flags are warnings
    only (usable, kept in the comparison)."""
    need = [c for c in ("run_id", "flags") if c not in frame.columns]
    if need:
        raise ReportError(f"quality summary: no column(s) {need} in {list(frame.columns)}")
    sev = [{m.group(1) for m in _FLAG.finditer(str(f))} for f in frame["flags"]]
    hit = ["error" in x for x in sev]
    if "usable" in frame.columns:
        hit = [h or not bool(u) for h, u in zip(hit, frame["usable"], strict=True)]
    if "selection" in frame.columns:
        hit = [h or str(s) == "excluded" for h, s in zip(hit, frame["selection"], strict=True)]
    out = frame[hit].copy()
    if "metadata" in out.columns:
        out["metadata"] = [_short_metadata(m) for m in out["metadata"]]
    if "source_file" in out.columns:
        out["source_file"] = [PurePath(str(p)).name for p in out["source_file"]]
    counts = flag_counts(frame["flags"])
    by = (
        "; ".join(f"{r.severity} {r.code}: {r.flags}" for r in counts.itertuples())
        if not counts.empty
        else "none"
    )
    warned: dict[str, list[str]] = {}
    for rid, f, h in zip(frame["run_id"], frame["flags"], hit, strict=True):
        if h:
            continue
        for code in dict.fromkeys(m.group(2) for m in _FLAG.finditer(str(f))):
            warned.setdefault(code, []).append(str(rid))
    warn = " ".join(
        f"Warnings only ({code}, usable and kept) on {len(ids)} runs: {', '.join(ids)}."
        for code, ids in warned.items()
    )
    n_unusable = int((~frame["usable"].astype(bool)).sum()) if "usable" in frame.columns else 0
    note = (
        f"{len(frame)} runs; printed: the {len(out)} with an error, not usable or excluded "
        f"({n_unusable} not usable). Flags by severity and code: {by}. {warn} Every run with "
        "its flags, full metadata and source path: tables/data_quality.csv and the HTML."
    )
    keys = tuple(c for c in ("run_id",) if c in frame.columns)
    return PrintSummary(out.reset_index(drop=True), " ".join(note.split()), keys)


def inputs_summary(frame: pd.DataFrame, *, role: str = "recording") -> PrintSummary:
    """The provenance's input files with those of one ``role`` (the recordings) as one
    row: how many, their folder, their total size and one SHA-256 over their hashes (of the
    hex digests joined by newlines in the order of their paths), so a printed page still
    pins every recording; the other inputs in full."""
    need = [c for c in ("role", "path", "sha256") if c not in frame.columns]
    if need:
        raise ReportError(f"inputs summary: no column(s) {need} in {list(frame.columns)}")
    mine = frame[frame["role"].astype(str) == role].sort_values("path")
    rest = frame[frame["role"].astype(str) != role]
    if mine.empty:
        return PrintSummary(frame.reset_index(drop=True), "", ("role",))
    digest = hashlib.sha256("\n".join(map(str, mine["sha256"])).encode("ascii")).hexdigest()
    folders = sorted({str(PurePath(str(p)).parent) for p in mine["path"]})
    where = folders[0] if len(folders) == 1 else f"{len(folders)} folders"
    row: dict[str, object] = dict.fromkeys(frame.columns)
    row.update(role=f"{role} ({len(mine)} files)", path=where, sha256=digest)
    if "size_bytes" in frame.columns:
        sizes = pd.to_numeric(mine["size_bytes"], errors="coerce")
        row["size_bytes"] = float(sizes.sum()) if sizes.notna().all() else None
    out = pd.concat([rest, pd.DataFrame([row])], ignore_index=True)
    note = (
        f"The {len(mine)} {role} files as one row: its sha256 is the SHA-256 of their hashes "
        "joined by newlines in path order; each file's hash: tables/provenance_inputs.csv."
    )
    return PrintSummary(out, note, ("role",))


def summarised(block: TableBlock, summary: Callable[[pd.DataFrame], PrintSummary]) -> TableBlock:
    """``block`` with the print frame, note and key columns of ``summary(block.frame)``."""
    s = summary(block.frame)
    note = " ".join(x for x in (block.print_note, s.note) if x)
    return dataclasses.replace(
        block, print_frame=s.frame, print_note=note, key_columns=s.key_columns
    )


# --- the printed document ---------------------------------------------------------------


FIGURE_MAX_HEIGHT_IN = 4.3
"""Tallest a figure prints [in]: two figures with their captions share a page."""


def figure_width_in(fig: FigureBlock, *, max_height_in: float = FIGURE_MAX_HEIGHT_IN) -> float:
    """Printed width of a figure [in]: its PNG's pixels over its dpi, at most the text
    width and at most as wide as keeps it ``max_height_in`` tall."""
    from PIL import Image

    with Image.open(io.BytesIO(fig.png)) as im:
        w_px, h_px = im.size
        dpi = im.info.get("dpi", (FIGURE_DPI, FIGURE_DPI))[0] or FIGURE_DPI
    w_in, h_in = w_px / float(dpi), h_px / float(dpi)
    scale = min(1.0, TEXT_WIDTH_IN / w_in, max_height_in / h_in)
    return round(w_in * scale, 3)


def _environment() -> jinja2.Environment:
    return jinja2.Environment(
        loader=jinja2.PackageLoader("fieldkit.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
    )


def _one_orientation(tables: list[PrintedTable]) -> list[PrintedTable]:
    """A section's tables all on landscape pages when one of them needs it: each change
    of orientation starts a page, and a table that fits portrait fits landscape too."""
    if any(t.orientation == "landscape" for t in tables):
        return [dataclasses.replace(t, orientation="landscape") for t in tables]
    return tables


def print_view(sections: Sequence[Section]) -> list[dict[str, Any]]:
    """The printed sections (``html_only`` left out) as the template's plain values."""
    view = []
    for s in sections:
        if s.html_only:
            continue
        tables = _one_orientation([printed_table(t) for t in s.tables])
        view.append(
            {
                "key": s.key,
                "title": s.title,
                "lead": s.lead,
                "paragraphs": s.paragraphs,
                "bullets": s.bullets,
                # the heading and text on the page of the tables that follow them: a
                # portrait page with a heading and a paragraph alone is a page lost
                "intro": tables[0].orientation if tables and not s.lead else "portrait",
                "tables": tables,
                "figures": [
                    {
                        "name": f.name,
                        "title": f.title,
                        "caption": f.caption,
                        "src": f.data_url,
                        "width_in": figure_width_in(f),
                    }
                    for f in s.figures
                    if f.printed
                ],
                "html_figures": [f.title for f in s.figures if not f.printed],
            }
        )
    return view


def page_css() -> str:
    """The ``@page`` geometry of :data:`A4_MM` with the margins above [mm]."""
    m = f"{TOP_MARGIN_MM:.2f}mm {SIDE_MARGIN_MM:.2f}mm {BOTTOM_MARGIN_MM:.2f}mm"
    foot = (
        '@bottom-right { content: "page " counter(page) " of " counter(pages); '
        "font-size: 7.5pt; color: #555; } "
        "@bottom-left { content: string(report-title); font-size: 7.5pt; color: #555; }"
    )
    return (
        f"@page {{ size: A4 portrait; margin: {m}; {foot} }}\n"
        f"@page landscape {{ size: A4 landscape; margin: {m}; {foot} }}"
    )


def render_print_html(sections: Sequence[Section], *, title: str, subtitle: str = "") -> str:
    """The report as the PDF prints it (template ``templates/print.html.j2``).

    Parameters
    ----------
    sections
        Every section in order, provenance included; ``html_only`` ones are left out.
    title, subtitle
        Heading of page one.
    """
    try:
        return (
            _environment()
            .get_template("print.html.j2")
            .render(
                title=title,
                subtitle=subtitle,
                sections=print_view(sections),
                page_css=Markup(page_css()),
                body_pt=BODY_FONT_PT,
                pad_pt=CELL_PAD_PT,
                border_pt=CELL_BORDER_PT,
            )
        )
    except jinja2.TemplateError as err:
        raise ReportError(f"print template: {err}") from err
