"""Figure style for print-readable, reproducible figures.

* Sizes for print: a full-width figure is the PDF's text width, 6.9 in (175 mm: A4 less
  17.4 mm margins, :mod:`fieldkit.report.printing`), a single column 3.5 in (89 mm); text is
  7.5-9 pt at that size, lines 1.1 pt, so a figure printed at its own size stays readable.
* Legends sit outside the axes (above them), never over the data.
* One colour, line style and label per controller (Okabe-Ito palette, safe for colour-blind
  readers; the line styles keep the curves apart in greyscale print).
* Axes are labelled ``Quantity [unit]`` by :func:`fieldkit.core.units.axis_label`.
* :func:`savefig` writes PNG and SVG (PDF on request) with the metadata that changes from
  run to run (dates, software version) stripped and SVG ids salted with a constant, so the
  same data gives the same bytes.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import matplotlib as mpl

from fieldkit.core.errors import ReportError, unknown_name

if TYPE_CHECKING:
    from matplotlib.figure import Figure

TEXT_WIDTH_IN = 6.9
"""Text width of the printed report [in] (175 mm on A4; the page margins follow from it)."""
SINGLE_COLUMN_IN = 3.5
"""Width of a single-column figure [in] (89 mm)."""
DOUBLE_COLUMN_IN = TEXT_WIDTH_IN
"""Width of a full-width figure [in]: the printed text width."""
DPI = 200
"""Resolution of PNG output [dots per inch]."""

RC_PARAMS: dict[str, Any] = {
    "font.family": "DejaVu Sans",  # shipped with matplotlib: the same glyphs everywhere
    "font.size": 8.5,
    "axes.titlesize": 9.0,
    "axes.labelsize": 8.5,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 7.5,
    "legend.frameon": False,
    "lines.linewidth": 1.1,
    "axes.linewidth": 0.8,
    "axes.grid": True,
    "grid.linewidth": 0.4,
    "grid.alpha": 0.5,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "figure.dpi": 100,
    "savefig.dpi": DPI,
    "figure.constrained_layout.use": True,
    "svg.fonttype": "path",  # text as outlines: renders the same in every viewer
    "svg.hashsalt": "fieldkit",  # deterministic element ids
    "pdf.fonttype": 42,
}
"""matplotlib rcParams of every fieldkit figure."""


@dataclass(frozen=True)
class ControllerStyle:
    """How one controller is drawn."""

    color: str
    """Hex colour."""
    linestyle: str | tuple[float, tuple[float, ...]]
    label: str
    """Name in legends (the paper's spelling)."""
    hatch: str = ""
    """Hatch of its bars, so bars stay distinct in greyscale."""

    def line_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :meth:`matplotlib.axes.Axes.plot`."""
        return {"color": self.color, "linestyle": self.linestyle, "label": self.label}


CONTROLLER_STYLES: dict[str, ControllerStyle] = {
    "passive": ControllerStyle("#555555", "-", "Passive", ""),
    "afsa-bp-ts": ControllerStyle("#D55E00", "-", "AFSA-BP&T-S", "//"),
    "afsa-bp-ts-2in": ControllerStyle("#882255", (0, (1, 1)), "AFSA-BP&T-S, two-input", "oo"),
    "bp-ts": ControllerStyle("#0072B2", "--", "BP&T-S", ".."),
    "vu-ts": ControllerStyle("#009E73", "-.", "VU T-S", "xx"),
    "ts-fixed": ControllerStyle("#E69F00", (0, (5, 1.5)), "T-S (fixed universe)", "\\\\"),
    "skyhook": ControllerStyle("#CC79A7", ":", "Skyhook", "--"),
    "lqr": ControllerStyle("#56B4E9", (0, (3, 1, 1, 1, 1, 1)), "LQR", "++"),
}
"""Styles of the controllers fieldkit knows, by registry name."""

PALETTE: tuple[str, ...] = (
    "#D55E00",
    "#0072B2",
    "#009E73",
    "#CC79A7",
    "#E69F00",
    "#56B4E9",
    "#000000",
    "#F0E442",
)
"""Okabe-Ito colours, for series that are not controllers (training methods ...)."""
_FALLBACK_COLOURS = ("#000000", "#F0E442", "#882255", "#44AA99", "#999933", "#AA4499")
_FALLBACK_STYLES: tuple[str, ...] = ("-", "--", "-.", ":")


def controller_style(name: str) -> ControllerStyle:
    """Style of a controller; unknown names get a style fixed by a hash of the name."""
    if name in CONTROLLER_STYLES:
        return CONTROLLER_STYLES[name]
    h = zlib.crc32(name.encode("utf-8"))
    return ControllerStyle(
        _FALLBACK_COLOURS[h % len(_FALLBACK_COLOURS)],
        _FALLBACK_STYLES[(h // 7) % len(_FALLBACK_STYLES)],
        name,
        "",
    )


@contextmanager
def figure_style() -> Iterator[None]:
    """Context in which figures are built and saved with :data:`RC_PARAMS`."""
    with mpl.rc_context(cast(Any, RC_PARAMS)):
        yield


_METADATA: dict[str, dict[str, Any]] = {
    "png": {"Software": None},
    "svg": {"Date": None, "Creator": None},
    "pdf": {"CreationDate": None, "ModDate": None, "Producer": None, "Creator": None},
}


def savefig(
    fig: Figure,
    path: str | Path,
    *,
    formats: Sequence[str] = ("png", "svg"),
    dpi: int = DPI,
) -> list[Path]:
    """Write ``fig`` as ``path.png`` and ``path.svg`` (and ``.pdf`` if asked), reproducibly.

    Parameters
    ----------
    fig
        The figure.
    path
        Output path; its suffix, if any, is replaced by each format's.
    formats
        Any of ``"png"``, ``"svg"``, ``"pdf"``.
    dpi
        PNG resolution [dots per inch].

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``formats``.
    """
    base = Path(path)
    if base.suffix.lstrip(".") in _METADATA:
        base = base.with_suffix("")
    written: list[Path] = []
    for fmt in formats:
        if fmt not in _METADATA:
            raise unknown_name("figure format", fmt, list(_METADATA))
        out = base.with_suffix(f".{fmt}")
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            with figure_style():
                fig.savefig(out, format=fmt, dpi=dpi, metadata=_METADATA[fmt])
        except OSError as err:
            raise ReportError(f"cannot write figure {str(out)!r}: {err}; check the path") from err
        written.append(out)
    return written
