"""The report as PDF, with the same content as the HTML.

:func:`write_pdf` renders the report's HTML with WeasyPrint (A4, the template's print
style sheet, figures from their embedded PNGs). WeasyPrint is given a URL fetcher that
allows only ``data:`` URLs, so rendering never touches the network or the file system.

Where WeasyPrint is not installed (it needs the system's Pango), the same sections are
drawn with matplotlib's ``PdfPages`` instead: headings, paragraphs, each table in its text
form and each figure on its own page. The engine used is returned and shown in the report
paths, so nobody mistakes one for the other.
"""

from __future__ import annotations

import io
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from fieldkit.core.atomic import atomic_write_bytes
from fieldkit.core.errors import ReportError
from fieldkit.report.html import Section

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
        for i, s in enumerate(sections, 1):
            lines.append(("h2", f"{i}. {s.title}"))
            for p in (*s.paragraphs, *(f"- {b}" for b in s.bullets)):
                lines += [("p", w) for w in textwrap.wrap(p, 110)] + [("p", "")]
            for t in s.tables:
                lines.append(("p", t.title))
                lines += [
                    ("mono", row[:180]) for row in (t.text or t.frame.to_string()).splitlines()
                ]
                lines.append(("p", ""))
        text_page(lines)
        for s in sections:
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
) -> str:
    """Write the report PDF atomically; return the engine used.

    Parameters
    ----------
    path
        Output file.
    html
        The rendered report (:func:`fieldkit.report.html.render_html`), used by WeasyPrint.
    sections
        The same sections (all of them, provenance included), used by the fallback.
    title
        Report title (fallback).
    engine
        ``"weasyprint"``, ``"matplotlib"`` or None (WeasyPrint when available).
    """
    chosen = engine or ("weasyprint" if weasyprint_available() else "matplotlib")
    if chosen not in ENGINES:
        from fieldkit.core.errors import unknown_name

        raise unknown_name("PDF engine", chosen, list(ENGINES))
    try:
        data = _pdf_weasyprint(html) if chosen == "weasyprint" else _pdf_matplotlib(sections, title)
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
