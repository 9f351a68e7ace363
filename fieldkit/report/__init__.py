"""Reports: the field tables, the paper's figures and the checks, as HTML and PDF.

* :mod:`.build`: :func:`build_report` (sections to ``report.html``, ``report.pdf`` and
  ``tables/*.csv``) and :func:`report_from_runs` (a store or runs to a report);
* :mod:`.figures`: the field comparison, PSD, attenuation, training and observer figures;
* :mod:`.html`, :mod:`.pdf`: the writers; :mod:`.style`: the figure look;
* :mod:`.provenance`: what produced a report (inputs, versions, parameters, seeds).

The public names are imported on first use (importing :mod:`.style` or :mod:`.figures`
stays light). How a report is put together: ``docs/report.md``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from fieldkit.core.lazy import lazy_exports

if TYPE_CHECKING:
    from fieldkit.report.build import ReportPaths, build_report, report_from_runs
    from fieldkit.report.html import FigureBlock, Section, TableBlock, render_html
    from fieldkit.report.pdf import write_pdf
    from fieldkit.report.provenance import Provenance, collect_provenance
    from fieldkit.report.style import controller_style, figure_style, savefig

_HOME = {
    "ReportPaths": "build",
    "build_report": "build",
    "report_from_runs": "build",
    "FigureBlock": "html",
    "Section": "html",
    "TableBlock": "html",
    "render_html": "html",
    "write_pdf": "pdf",
    "Provenance": "provenance",
    "collect_provenance": "provenance",
    "controller_style": "style",
    "figure_style": "style",
    "savefig": "style",
}

__all__ = [
    "FigureBlock",
    "Provenance",
    "ReportPaths",
    "Section",
    "TableBlock",
    "build_report",
    "collect_provenance",
    "controller_style",
    "figure_style",
    "render_html",
    "report_from_runs",
    "savefig",
    "write_pdf",
]

__getattr__ = lazy_exports(__name__, _HOME)
