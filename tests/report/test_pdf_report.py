"""The PDF report: written, the sections' content in print form, every page renders
(poppler); the matplotlib fallback. The print layout itself: ``test_pdf_layout.py``."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from PIL import Image

from fieldkit.core.errors import FieldkitError
from fieldkit.report.html import FigureBlock, Section, TableBlock, provenance_section
from fieldkit.report.pdf import weasyprint_available, write_pdf
from fieldkit.report.provenance import collect_provenance
from tests.report.report_helpers import Built

POPPLER = shutil.which("pdftoppm") and shutil.which("pdfinfo") and shutil.which("pdftotext")
needs_poppler = pytest.mark.skipif(
    not POPPLER,
    reason="poppler-utils (pdftoppm, pdfinfo, pdftotext) not installed: "
    "apt-get install -y poppler-utils",
)


def _pages(pdf: Path) -> int:
    out = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True)
    line = next(x for x in out.stdout.splitlines() if x.startswith("Pages:"))
    return int(line.split()[1])


def _render_all(pdf: Path, tmp: Path) -> list[Path]:
    subprocess.run(
        ["pdftoppm", "-r", "30", "-png", str(pdf), str(tmp / "page")],
        check=True,
        capture_output=True,
        timeout=120,
    )
    return sorted(tmp.glob("page-*.png"))


def _assert_not_blank(png: Path) -> None:
    arr = np.asarray(Image.open(png).convert("L"), dtype=float)
    assert arr.std() > 1.0, f"{png.name} renders blank"


def test_pdf_written_by_weasyprint(built: Built) -> None:
    data = built.paths.pdf.read_bytes()
    assert data.startswith(b"%PDF-")
    assert data.rstrip().endswith(b"%%EOF")
    expected = "weasyprint" if weasyprint_available() else "matplotlib"
    assert built.paths.pdf_engine == expected


@needs_poppler
def test_every_page_renders(built: Built, tmp_path: Path) -> None:
    n = _pages(built.paths.pdf)
    assert n >= 6  # six sections, wide tables on landscape pages
    pngs = _render_all(built.paths.pdf, tmp_path)
    assert len(pngs) == n
    for p in pngs:
        _assert_not_blank(p)


@needs_poppler
def test_pdf_holds_the_same_content(built: Built) -> None:
    text = subprocess.run(
        ["pdftotext", "-layout", str(built.paths.pdf), "-"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for heading in (
        "Summary",
        "Field results",
        "Simulation studies",
        "Comfort (ISO 2631-1)",
        "Data quality",
        "Provenance",
        "Table 6 - field test",
    ):
        assert heading in text
    rms = built.field.table6().values["passive"]["body_acc"]
    assert f"{rms:.3f}" in text
    # per-run tables print as summaries, each saying where the full table is
    flat = " ".join(text.split())
    assert "Runs and flags (summary)" in flat
    assert "Flags by severity and code" in flat
    assert "Per-run metrics (valid runs) (summary)" in flat
    assert f"CSV: tables/data_quality.csv ({len(built.runs)} rows)" in flat


@needs_poppler
def test_matplotlib_fallback_renders(tmp_path: Path) -> None:
    fig = Figure(figsize=(4, 3))
    fig.subplots().plot([0, 1, 2], [0, 1, 0])
    prov = collect_provenance(command=["x"])
    wide = pd.DataFrame(
        {"key": ["a", "b"], **{f"column_{i:02d}_value": [1.5, 2.5] for i in range(20)}}
    )
    per_run = TableBlock.from_frame("runs", pd.DataFrame({"x": range(50)}), title="R")
    per_run = dataclasses.replace(
        per_run, print_frame=pd.DataFrame({"n": [50]}), print_note="the runs: tables/runs.csv"
    )
    sections = [
        Section(
            "summary",
            "Summary",
            paragraphs=("An answer. " * 40,),
            tables=(
                TableBlock.from_frame("t", pd.DataFrame({"a": [1.0, 2.0]}), title="T"),
                dataclasses.replace(
                    TableBlock.from_frame("w", wide, title="W"), key_columns=("key",)
                ),
                per_run,
            ),
            figures=(FigureBlock.from_figure("f", fig, title="F", caption="c"),),
        ),
        Section("panels", "Run panels", paragraphs=("only in the HTML",), html_only=True),
        provenance_section(prov),
    ]
    out = tmp_path / "r.pdf"
    assert (
        write_pdf(out, html="", sections=sections, title="t", engine="matplotlib") == "matplotlib"
    )
    assert _pages(out) == 2  # the text page, the figure page
    for p in _render_all(out, tmp_path):
        _assert_not_blank(p)
    text = subprocess.run(
        ["pdftotext", "-layout", str(out), "-"], capture_output=True, text=True, check=True
    ).stdout
    flat = " ".join(text.split())
    # no column cut: the wide table in column groups, each with the key column
    assert all(f"column_{i:02d}_value" in flat for i in range(20))
    assert flat.count(" key ") >= 2
    assert "R (summary)" in flat
    assert "the runs: tables/runs.csv" in flat
    assert "Run panels" not in flat
    with pytest.raises(FieldkitError, match=r"PDF engine"):
        write_pdf(out, html="", sections=sections, title="t", engine="latex")
