"""The report as PDF: the printed edition of the report's sections.

:func:`write_pdf` renders the sections' print HTML (:mod:`fieldkit.report.printing`:
A4, per-run tables summarised, wide tables on landscape pages or split, figures at print
size) with WeasyPrint, through a URL fetcher that allows only ``data:`` URLs, so rendering
never touches the network or the file system.

Where WeasyPrint is not installed (it needs the system's Pango), the same sections are
drawn with matplotlib's ``PdfPages`` instead: headings, paragraphs, each table's print
frame in text form (split into column groups that fit the page) and each figure on its own
page. The engine used is returned and shown in the report paths, so nobody mistakes one for
the other.
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fieldkit.core.atomic import atomic_write_bytes
from fieldkit.core.errors import ReportError
from fieldkit.report.html import Section, TableBlock
from fieldkit.report.printing import format_cell, plan_columns, printable_frame, render_print_html

ENGINES = ("weasyprint", "matplotlib")
"""PDF engines, in order of preference."""


def weasyprint_available() -> bool:
    """True when WeasyPrint and its system libraries load."""
    try:
        import weasyprint  # type: ignore[import-untyped]  # noqa: F401
    except (ImportError, OSError):
        return False
    return True


def _pdf_weasyprint(html: str) -> bytes:
    import weasyprint
    from weasyprint.urls import URLFetcher  # type: ignore[import-untyped]

    fetcher = URLFetcher(allowed_protocols=["data"])
    doc = weasyprint.HTML(string=html, url_fetcher=fetcher, base_url=None)
    out: Any = doc.write_pdf()
    return bytes(out)


_MONO_CHARS = 150
"""Characters of a fallback text line (6 pt monospace across A4 less margins)."""


def _text_parts(t: TableBlock) -> list[str]:
    """A table's print frame as text, split into column groups of at most
    :data:`_MONO_CHARS` characters, each repeating the key columns."""
    df = printable_frame(t.print_frame if t.print_frame is not None else t.frame)
    if df.empty:
        return [df.to_string(index=False)]
    cells = df.map(format_cell)
    widths = {c: float(max(len(c), *(len(v) for v in cells[c])) + 2) for c in cells.columns}
    keys = [k for k in t.key_columns if k in widths] or list(cells.columns[:1])
    plan = plan_columns(widths, key_columns=keys, portrait_pt=_MONO_CHARS, landscape_pt=_MONO_CHARS)
    return [cells[list(p)].to_string(index=False) for p in plan.parts]


def _pdf_matplotlib(sections: Sequence[Section], title: str) -> bytes:
    import matplotlib.image as mpimg
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure

    a4 = (8.27, 11.69)
    buf = io.BytesIO()
    with PdfPages(buf, metadata={"Creator": None, "Producer": None, "CreationDate": None}) as pdf:

        def text_page(lines: list[tuple[str, str]]) -> None:
            fig = Figure(figsize=a4)
            y = 0.96
            for kind, line in lines:
                size = {"h1": 16, "h2": 12, "mono": 6.0}.get(kind, 8.5)
                family = "monospace" if kind == "mono" else "sans-serif"
                fig.text(0.06, y, line, fontsize=size, family=family, va="top")
                y -= size / 72 / a4[1] * 1.45
                if y < 0.04:
                    pdf.savefig(fig)
                    fig = Figure(figsize=a4)
                    y = 0.96
            pdf.savefig(fig)

        lines: list[tuple[str, str]] = [("h1", title)]
        for i, s in enumerate((s for s in sections if not s.html_only), 1):
            lines.append(("h2", f"{i}. {s.title}"))
            for p in (*s.lead, *s.paragraphs, *(f"- {b}" for b in s.bullets)):
                lines += [("p", w) for w in textwrap.wrap(p, 110)] + [("p", "")]
            for t in s.tables:
                lines.append(("p", t.title + (" (summary)" if t.print_frame is not None else "")))
                for part in _text_parts(t):
                    lines += [("mono", row) for row in part.splitlines()] + [("p", "")]
                if t.print_note:
                    lines += [("p", w) for w in textwrap.wrap(t.print_note, 110)]
                lines.append(("p", f"CSV: tables/{t.name}.csv"))
                lines.append(("p", ""))
        text_page(lines)
        for s in sections:
            if s.html_only:
                continue
            for f in s.figures:
                fig = Figure(figsize=a4)
                ax = fig.add_axes((0.05, 0.12, 0.9, 0.8))
                ax.imshow(mpimg.imread(io.BytesIO(f.png), format="png"))
                ax.set_axis_off()
                cap = "\n".join(textwrap.wrap(f"{f.title}. {f.caption}", 110))
                fig.text(0.06, 0.1, cap, fontsize=8.5, va="top")
                pdf.savefig(fig)
    return buf.getvalue()


def write_pdf(
    path: str | Path,
    *,
    html: str,
    sections: Sequence[Section],
    title: str,
    engine: str | None = None,
    subtitle: str = "",
) -> str:
    """Write the report PDF atomically; return the engine used.

    Parameters
    ----------
    path
        Output file.
    html
        The interactive report (:func:`fieldkit.report.html.render_html`); the PDF is
        rendered from ``sections`` instead (its own print layout), so this is not read.
    sections
        Every section in order, provenance included (``html_only`` ones are left out).
    title, subtitle
        Report heading.
    engine
        ``"weasyprint"``, ``"matplotlib"`` or None (WeasyPrint when available).
    """
    chosen = engine or ("weasyprint" if weasyprint_available() else "matplotlib")
    if chosen not in ENGINES:
        from fieldkit.core.errors import unknown_name

        raise unknown_name("PDF engine", chosen, list(ENGINES))
    try:
        if chosen == "weasyprint":
            data = _pdf_weasyprint(render_print_html(sections, title=title, subtitle=subtitle))
        else:
            data = _pdf_matplotlib(sections, title)
    except ImportError as err:
        raise ReportError(
            f"PDF engine {chosen!r} is not usable: {err}; install weasyprint or use "
            "engine='matplotlib'"
        ) from err
    try:
        atomic_write_bytes(Path(path), data)
    except OSError as err:
        raise ReportError(f"cannot write {str(path)!r}: {err}") from err
    return chosen
