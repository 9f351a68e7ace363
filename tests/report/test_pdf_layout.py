"""The printed report's layout: per-run tables summarised, no table cut, nothing past the
printable area, every column heading in the PDF's text, figures at print size with their
legends off the data.

The layout is checked twice, independently of the width estimate that plans it: in
WeasyPrint's own box tree (every table and image box inside its page's content box) and in
the PDF (``pdftotext -bbox``: every word inside the page's margins).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import matplotlib as mpl
import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from fieldkit.analysis.spectra import welch_psd
from fieldkit.report.figures import (
    attenuation_bars,
    field_comparison,
    observer_tracking,
    psd_comparison,
    training_curves,
)
from fieldkit.report.html import Section, TableBlock, provenance_section
from fieldkit.report.pdf import weasyprint_available
from fieldkit.report.printing import (
    LANDSCAPE_TEXT_PT,
    PORTRAIT_TEXT_PT,
    QUANTITY,
    SIDE_MARGIN_MM,
    TABLE_FONT_PT,
    flag_counts,
    format_cell,
    plan_columns,
    plan_table,
    printed_table,
    quality_summary,
    render_print_html,
    run_metrics_summary,
    selection_summary,
    summarised,
    text_width_pt,
)
from fieldkit.report.style import TEXT_WIDTH_IN, figure_style
from tests.report.report_helpers import SCRIPT, Built

mpl.use("Agg")

POPPLER = shutil.which("pdftotext") and shutil.which("pdfinfo")
needs_poppler = pytest.mark.skipif(
    not POPPLER, reason="poppler-utils (pdftotext, pdfinfo) not installed"
)
needs_weasyprint = pytest.mark.skipif(
    not weasyprint_available(), reason="WeasyPrint (and its Pango) not installed"
)
PX_PER_PT = 96.0 / 72.0
"""CSS pixels per point (WeasyPrint's layout unit is the CSS px)."""


# --- helpers --------------------------------------------------------------------------


def _every_section(built: Built) -> list[Section]:
    return [*built.sections, provenance_section(built.provenance)]


def _render(html: str) -> Any:
    import weasyprint  # type: ignore[import-untyped]

    return weasyprint.HTML(string=html).render()


def _boxes(box: Any) -> Iterator[Any]:
    yield box
    for child in getattr(box, "children", ()) or ():
        yield from _boxes(child)


def _overflows(document: Any, tags: Sequence[str] = ("table", "img")) -> list[str]:
    """Every table or image box that reaches past its page's content box [pt]."""
    out = []
    for n, page in enumerate(document.pages, 1):
        pb = page._page_box
        left, top = pb.content_box_x(), pb.content_box_y()
        right, bottom = left + pb.width, top + pb.height
        for b in _boxes(pb):
            if getattr(b, "element_tag", None) not in tags or not hasattr(b, "border_width"):
                continue
            x0, y0 = b.border_box_x(), b.border_box_y()
            x1, y1 = x0 + b.border_width(), y0 + b.border_height()
            tol = 0.5
            if x0 < left - tol or x1 > right + tol or y1 > bottom + tol or y0 < top - tol:
                out.append(
                    f"page {n}: <{b.element_tag}> [{x0:.0f}, {x1:.0f}] x [{y0:.0f}, {y1:.0f}] px "
                    f"outside [{left:.0f}, {right:.0f}] x [{top:.0f}, {bottom:.0f}] px"
                )
    return out


def _pdf_text(pdf: Path) -> str:
    return subprocess.run(
        ["pdftotext", "-layout", str(pdf), "-"], capture_output=True, text=True, check=True
    ).stdout


def _flat(text: str) -> str:
    return " ".join(text.split())


def _pages(pdf: Path) -> int:
    out = subprocess.run(["pdfinfo", str(pdf)], capture_output=True, text=True, check=True)
    return int(re.search(r"^Pages:\s+(\d+)", out.stdout, re.M).group(1))  # type: ignore[union-attr]


def _words_outside_margins(pdf: Path) -> list[str]:
    """Words of the PDF (``pdftotext -bbox``) outside the left and right page margins."""
    xhtml = subprocess.run(
        ["pdftotext", "-bbox", str(pdf), "-"], capture_output=True, text=True, check=True
    ).stdout
    margin = SIDE_MARGIN_MM / 25.4 * 72.0
    bad = []
    for n, page in enumerate(
        re.finditer(r'<page width="([\d.]+)" height="([\d.]+)">(.*?)</page>', xhtml, re.S), 1
    ):
        width = float(page.group(1))
        for w in re.finditer(
            r'<word xMin="([\d.]+)" yMin="[\d.]+" xMax="([\d.]+)" yMax="[\d.]+">(.*?)</word>',
            page.group(3),
        ):
            x0, x1 = float(w.group(1)), float(w.group(2))
            if x0 < margin - 1.0 or x1 > width - margin + 1.0:
                bad.append(f"page {n}: {w.group(3)!r} at x = {x0:.1f}-{x1:.1f} pt")
    return bad


# --- the column plan ------------------------------------------------------------------


def _wide_frame(n_cols: int = 40, n_rows: int = 6) -> pd.DataFrame:
    rng = np.random.default_rng(3)
    data: dict[str, Any] = {"controller": [f"ctrl-{i % 3}" for i in range(n_rows)]}
    data["metric"] = [f"metric {i}" for i in range(n_rows)]
    for j in range(n_cols - 2):
        data[f"rms_w_column_{j:02d}_value"] = rng.normal(0.0, 10.0 ** (j % 5), n_rows)
    return pd.DataFrame(data)


def test_text_width_matches_the_font_metrics() -> None:
    # DejaVu Sans: "0" advances 0.636 em; widths scale with the font size
    assert text_width_pt("0" * 10, 10.0) == pytest.approx(63.6 * 1.04, rel=0.01)
    assert text_width_pt("abc", 14.0) == pytest.approx(2 * text_width_pt("abc", 7.0))
    assert text_width_pt("W", bold=True) > text_width_pt("W")


def test_plan_columns_orientation_and_split() -> None:
    assert plan_columns({"a": 100.0, "b": 100.0}).orientation == "portrait"
    land = plan_columns({"a": 300.0, "b": 300.0})
    assert (land.orientation, land.parts) == ("landscape", (("a", "b"),))
    widths = {"k": 60.0, **{f"c{i}": 100.0 for i in range(20)}}
    plan = plan_columns(widths, key_columns=["k"])
    assert plan.orientation == "landscape"
    assert all(p[0] == "k" for p in plan.parts)
    assert [c for p in plan.parts for c in p[1:]] == [f"c{i}" for i in range(20)]
    assert all(plan.part_width_pt(i) <= LANDSCAPE_TEXT_PT for i in range(len(plan.parts)))
    # as few parts as a greedy fill needs: (743 - 60) // 100 = 6 per part -> 4 parts
    room = int((LANDSCAPE_TEXT_PT - 60.0) // 100.0)
    assert len(plan.parts) == -(-20 // room)
    sizes = [len(p) - 1 for p in plan.parts]
    assert max(sizes) - min(sizes) <= 1  # about equal parts


def test_forty_column_table_splits_and_prints_every_header(tmp_path: Path) -> None:
    frame = _wide_frame(n_rows=13)  # more rows than a table printed transposed
    block = TableBlock.from_frame("wide40", frame, title="Forty columns", wide=True)
    cells = frame.map(format_cell)
    plan = plan_table(cells, key_columns=("controller", "metric"))
    assert plan.orientation == "landscape"
    assert len(plan.parts) >= 3
    assert plan.font_pt == TABLE_FONT_PT
    for i, part in enumerate(plan.parts):
        assert part[:2] == ("controller", "metric")
        assert plan.part_width_pt(i) <= LANDSCAPE_TEXT_PT
    printed = [c for p in plan.parts for c in p[2:]]
    assert printed == list(frame.columns[2:])  # every column once, in order
    pt = printed_table(block)
    assert len(pt.parts) == len(plan.parts)
    assert pt.headers == tuple(frame.columns)
    if not (weasyprint_available() and POPPLER):
        pytest.skip("WeasyPrint or poppler missing")
    html = render_print_html([Section("t", "T", tables=(block,))], title="forty")
    doc = _render(html)
    assert _overflows(doc) == []
    pdf = tmp_path / "wide.pdf"
    doc.write_pdf(pdf)
    text = _flat(_pdf_text(pdf))
    missing = [c for c in frame.columns if c not in text]
    assert missing == []
    assert _words_outside_margins(pdf) == []


def test_estimate_is_not_short_of_the_layout() -> None:
    """The planned width of a table that just fits portrait is at least WeasyPrint's."""
    if not weasyprint_available():
        pytest.skip("WeasyPrint missing")
    frame = _wide_frame(n_cols=6)
    block = TableBlock.from_frame("w6", frame, title="six")
    pt = printed_table(block)
    est = sum(plan_table(frame.map(format_cell)).widths_pt.values())
    doc = _render(render_print_html([Section("t", "T", tables=(block,))], title="x"))
    tables = [
        b
        for p in doc.pages
        for b in _boxes(p._page_box)
        if getattr(b, "element_tag", None) == "table" and type(b).__name__ == "TableBox"
    ]
    real_pt = max(b.border_width() for b in tables) / PX_PER_PT
    assert pt.orientation == "portrait"
    assert est >= real_pt * 0.995
    assert est <= real_pt * 1.10  # and not wasteful


# --- summaries of per-run tables ------------------------------------------------------


def _metrics_frame() -> pd.DataFrame:
    rng = np.random.default_rng(1)
    rows = [
        {
            "run_id": f"camp/{c}/{i:02d}",
            "controller": c,
            "run_index": i,
            "rms_body_acc": float(rng.normal(1.8 if c == "passive" else 0.7, 0.05)),
            "rms_w_roll_acc": float(rng.normal(0.3, 0.02)),
            "n_dropped": int(rng.integers(0, 3)),
            "selected": i == 1,
        }
        for c, n in (("passive", 4), ("bp-ts", 3))
        for i in range(n)
    ]
    return pd.DataFrame(rows)


def test_run_metrics_summary_is_pandas_groupby() -> None:
    df = _metrics_frame()
    s = run_metrics_summary(df)
    assert list(s.frame.columns) == [QUANTITY, "passive (n = 4)", "bp-ts (n = 3)"]
    # every column of the full table is a row of the summary
    assert list(s.frame[QUANTITY]) == list(df.columns.drop("controller"))
    assert s.key_columns == (QUANTITY,)
    got = s.frame.set_index(QUANTITY)
    for c, sub in df.groupby("controller"):
        head = f"{c} (n = {len(sub)})"
        for col in ("rms_body_acc", "rms_w_roll_acc", "n_dropped"):
            x = sub[col].to_numpy(dtype=float)
            want = f"{format_cell(x.mean())} \u00b1 {format_cell(float(np.std(x, ddof=1)))}"
            assert got.at[col, head] == want
        assert got.at["run_id", head] == f"{len(sub)} runs"
        assert got.at["selected", head] == f"1 of {len(sub)}"  # the best-matched run
        assert got.at["run_index", head] == f"0-{len(sub) - 1}"  # an identifier: its range
    assert "7 runs by controller" in s.note


def test_checks_summary_lists_the_runs_with_an_error() -> None:
    from fieldkit.report.printing import checks_summary

    df = pd.DataFrame(
        {
            "run": ["a/1", "a/2", "b/1"],
            "controller": ["a", "a", "b"],
            "rms_sprung_velocity_mps": [0.1, 0.2, np.nan],
            "error": ["", "", "observer diverged"],
        }
    )
    s = checks_summary(df)
    got = s.frame.set_index(QUANTITY)
    assert got.at["error", "b (n = 1)"] == "1 flagged"
    assert got.at["error", "a (n = 2)"] == "0 flagged"
    assert got.at["rms_sprung_velocity_mps", "a (n = 2)"] == "0.15 \u00b1 0.07071"
    assert got.at["rms_sprung_velocity_mps", "b (n = 1)"] == "-"
    assert "1 with error: b/1: observer diverged." in s.note


def test_quality_summary_keeps_the_flagged_runs_only() -> None:
    meta = json.dumps({"operator_notes": SCRIPT, "timing": {"x": 1}, "seed": 3})
    df = pd.DataFrame(
        {
            "run_id": ["r1", "r2", "r3", "r4"],
            "controller": ["p", "p", "b", "b"],
            "usable": [True, False, True, True],
            "flags": [
                "none",
                "error dropout [body_acc]: 3 s missing; warning gap: 0.2 s",
                "warning speed_band: 4.9 m/s",
                "none",
            ],
            "selection": ["selected", "excluded", "candidate", "excluded"],
            "reason": ["", "not usable", "", "speed off"],
            "source_file": ["/a/b/r1.mcap"] * 4,
            "metadata": [meta] * 4,
        }
    )
    s = quality_summary(df)
    assert list(s.frame["run_id"]) == ["r2", "r4"]  # error or excluded; r3 has a warning
    assert list(s.frame.columns) == list(df.columns)
    assert set(s.frame["source_file"]) == {"r1.mcap"}
    assert all("timing" not in m and "operator_notes=" in m for m in s.frame["metadata"])
    counts = flag_counts(df["flags"])
    assert counts.to_dict("records") == [
        {"severity": "error", "code": "dropout", "flags": 1},
        {"severity": "warning", "code": "gap", "flags": 1},
        {"severity": "warning", "code": "speed_band", "flags": 1},
    ]
    assert "4 runs; printed: the 2 with an error" in s.note
    assert "Warnings only (speed_band, usable and kept) on 1 runs: r3." in s.note
    assert "1 not usable" in s.note
    assert "error dropout: 1; warning gap: 1; warning speed_band: 1" in s.note


def test_selection_summary_keeps_selected_and_excluded() -> None:
    df = pd.DataFrame(
        {
            "run_id": ["a", "b", "c"],
            "controller": ["p", "p", "p"],
            "status": ["selected", "candidate", "excluded"],
            "total": [0.9, 0.8, np.nan],
        }
    )
    s = selection_summary(df)
    assert list(s.frame["run_id"]) == ["a", "c"]
    assert list(s.frame.columns) == list(df.columns)
    assert "The 1 other candidates" in s.note
    block = summarised(TableBlock.from_frame("sel", df, title="S"), selection_summary)
    assert block.print_frame is not None
    assert block.key_columns == ("run_id",)
    assert len(block.frame) == 3  # the CSV keeps every run


def test_inputs_summary_pins_every_recording_with_one_hash() -> None:
    import hashlib

    from fieldkit.report.printing import inputs_summary

    hashes = [hashlib.sha256(bytes([i])).hexdigest() for i in range(3)]
    df = pd.DataFrame(
        {
            "role": ["catalog", "recording", "recording", "recording"],
            "path": ["/s/catalog.sqlite", "/r/b.mcap", "/r/a.mcap", "/r/c.mcap"],
            "size_bytes": [10.0, 1.0, 2.0, 3.0],
            "sha256": ["f" * 64, hashes[1], hashes[0], hashes[2]],
        }
    )
    s = inputs_summary(df)
    assert list(s.frame["role"]) == ["catalog", "recording (3 files)"]
    rec = s.frame.iloc[1]
    # a.mcap, b.mcap, c.mcap in path order
    assert rec["sha256"] == hashlib.sha256("\n".join(hashes).encode()).hexdigest()
    assert rec["path"] == "/r"
    assert rec["size_bytes"] == 6.0
    assert list(s.frame.columns) == list(df.columns)


# --- the built report -----------------------------------------------------------------

PER_RUN = ("run_metrics", "selection_scores", "data_quality", "observer", "replay_open_loop")


def test_per_run_tables_print_as_summaries(built: Built) -> None:
    blocks = {t.name: t for s in _every_section(built) for t in s.tables}
    for name in PER_RUN:
        if name not in blocks:
            continue  # the checks section is not in the shared test report
        t = blocks[name]
        assert t.print_frame is not None, name
        assert t.print_note, name
        assert t.print_frame.size < t.frame.size, name  # fewer cells than the CSV
    # the full tables stay in the CSVs
    csv = pd.read_csv(built.paths.out_dir / "tables" / "data_quality.csv")
    assert len(csv) == len(built.runs)


@needs_weasyprint
def test_nothing_extends_past_the_printable_area(built: Built) -> None:
    html = render_print_html(_every_section(built), title="Test report")
    doc = _render(html)
    assert _overflows(doc) == []
    for p in doc.pages:
        w_pt, h_pt = p.width / PX_PER_PT, p.height / PX_PER_PT
        assert sorted((round(w_pt), round(h_pt))) == [595, 842]  # A4 either way round


@needs_poppler
def test_no_word_outside_the_margins(built: Built) -> None:
    if built.paths.pdf_engine != "weasyprint":
        pytest.skip("the matplotlib fallback has its own layout")
    assert _words_outside_margins(built.paths.pdf) == []


@needs_poppler
def test_every_column_heading_is_in_the_pdf(built: Built) -> None:
    if built.paths.pdf_engine != "weasyprint":
        pytest.skip("the matplotlib fallback prints text tables")
    text = _flat(_pdf_text(built.paths.pdf))
    missing = []
    n_tables = 0
    for s in _every_section(built):
        if s.html_only:
            continue
        for t in s.tables:
            n_tables += 1
            heads = printed_table(t).headers
            if t.name in PER_RUN:
                # a per-run table's summary keeps the full table's headings (the
                # controller ones head the summary's columns)
                assert set(map(str, t.frame.columns)) - {"controller"} <= set(heads), t.name
            missing += [f"{t.name}: {h!r}" for h in heads if _flat(h) not in text]
    assert n_tables >= 8
    assert missing == []
    for lost in (
        "p_permutation",
        "hedges_g",
        "n_dropped",
        "rms_w_roll_acc",
        "vdv_roll_acc",
        "mtvv_roll_acc",
        "crest_roll_acc",
    ):
        assert lost in text


@needs_poppler
def test_page_one_has_the_verdicts(built: Built) -> None:
    if built.paths.pdf_engine != "weasyprint":
        pytest.skip("WeasyPrint only")
    first = subprocess.run(
        ["pdftotext", "-l", "1", "-layout", str(built.paths.pdf), "-"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    summary = next(s for s in built.sections if s.key == "summary")
    for line in summary.lead:
        assert _flat(line)[:60] in _flat(first)
    assert "1. Summary" in first


def test_print_html_escapes_and_leaves_out_html_only_sections() -> None:
    frame = pd.DataFrame({"run_id": ["x"], "note": [SCRIPT]})
    html = render_print_html(
        [
            Section("a", f"A {SCRIPT}", tables=(TableBlock.from_frame("t", frame, title="T"),)),
            Section("runs", "Runs only in the HTML", html_only=True),
        ],
        title=SCRIPT,
    )
    assert "<script>" not in html
    assert "&lt;script&gt;" in html
    assert "Runs only in the HTML" not in html


# --- figures at print size, legends off the data --------------------------------------


def _run(seed: int, scale: float) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 20.0, 1.0 / 100.0)
    return pd.DataFrame(
        {
            "t": t,
            "body_acc": scale * rng.standard_normal(t.size),
            "pitch_acc": scale * np.sin(2 * np.pi * 1.3 * t),
            "roll_acc": 0.3 * scale * rng.standard_normal(t.size),
        }
    )


def _figure(name: str) -> Figure:
    runs = {"passive": _run(0, 1.8), "afsa-bp-ts": _run(1, 0.7), "bp-ts": _run(2, 0.8)}
    imp = pd.DataFrame(
        {"bp-ts": [60.0, 40.0, 38.0], "afsa-bp-ts": [62.0, 43.0, 41.0]},
        index=["Sprung mass", "Pitch", "Roll"],
    )
    t = np.arange(0.0, 5.0, 0.01)
    if name == "fig14":
        return field_comparison(runs, controllers=["afsa-bp-ts", "bp-ts"])
    if name == "psd":
        spectra = {
            ch: {k: welch_psd(df[ch], 100.0, channel=ch, unit="m/s^2") for k, df in runs.items()}
            for ch in ("body_acc", "pitch_acc", "roll_acc")
        }
        return psd_comparison(spectra)
    if name == "attenuation":
        return attenuation_bars(
            imp,
            reference_pct=imp + 1.0,
            ci_low=imp - 2.0,
            ci_high=imp + 2.5,
            ci_centre=imp - 0.5,
        )
    if name == "fig8":
        return training_curves({"BP": np.linspace(30, 10, 50), "AFSA-BP": np.linspace(30, 4, 50)})
    return observer_tracking(t, {"v": (np.sin(t), 0.9 * np.sin(t))})


def _overlap(a: Any, b: Any) -> bool:
    return bool(a.x0 < b.x1 - 0.5 and b.x0 < a.x1 - 0.5 and a.y0 < b.y1 - 0.5 and b.y0 < a.y1 - 0.5)


@pytest.mark.parametrize("name", ["fig14", "psd", "attenuation", "fig8", "fig5"])
def test_figure_legends_are_off_the_data(name: str) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = _figure(name)
    assert fig.get_figwidth() <= TEXT_WIDTH_IN + 1e-9  # prints at its own size
    canvas = FigureCanvasAgg(fig)
    with figure_style():
        canvas.draw()  # type: ignore[no-untyped-call]
    r = canvas.get_renderer()  # type: ignore[no-untyped-call]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    legends = [*fig.legends, *(leg for ax in axes if (leg := ax.get_legend()) is not None)]
    assert legends, name
    for leg in legends:
        box = leg.get_window_extent(r)
        for ax in axes:
            assert not _overlap(box, ax.get_window_extent(r)), f"{name}: legend over an axes"
            for title in (ax.title, ax._left_title, ax._right_title):  # type: ignore[attr-defined]
                if title.get_text():
                    assert not _overlap(box, title.get_window_extent(r)), f"{name}: over a title"


def test_attenuation_bars_draw_the_intervals() -> None:
    imp = pd.DataFrame({"bp-ts": [60.0, 40.0]}, index=["Sprung mass", "Pitch"])
    fig = attenuation_bars(imp, ci_low=imp - 2.0, ci_high=imp + 3.0)
    ax = fig.axes[0]
    segs = [
        seg
        for coll in ax.collections
        for seg in getattr(coll, "get_segments", list)()
        if len(seg) == 2 and seg[0][0] == seg[1][0]
    ]
    spans = sorted((round(min(s[0][1], s[1][1]), 6), round(max(s[0][1], s[1][1]), 6)) for s in segs)
    assert spans == [(38.0, 43.0), (58.0, 63.0)]
    labels = {t.get_text() for t in ax.texts}
    assert {"60.0", "40.0"} <= labels
    from fieldkit.core.errors import ReportError

    with pytest.raises(ReportError, match="give both ci_low and ci_high"):
        attenuation_bars(imp, ci_low=imp)
    with pytest.raises(ReportError, match="does not contain its centre"):
        attenuation_bars(imp, ci_low=imp + 1.0, ci_high=imp + 2.0)


@needs_poppler
def test_demo_sized_page_budget(built: Built) -> None:
    """The shared test report (13 runs) prints in a handful of pages; the 60-run demo's
    budget (20 pages) is measured by benchmarks/bench_report.py."""
    if built.paths.pdf_engine != "weasyprint":
        pytest.skip("WeasyPrint only")
    assert _pages(built.paths.pdf) <= 16
    assert pytest.approx(TEXT_WIDTH_IN * 72.0) == PORTRAIT_TEXT_PT


def test_a_figure_kept_for_the_html_is_named_not_printed() -> None:
    import matplotlib.pyplot as plt

    from fieldkit.report.html import FigureBlock, Section
    from fieldkit.report.printing import print_view

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    shown = FigureBlock.from_figure("a", fig, title="Printed one")
    kept = FigureBlock.from_figure("b", fig, title="HTML one", printed=False)
    plt.close(fig)
    (view,) = print_view([Section("s", "S", figures=(shown, kept))])
    assert [f["title"] for f in view["figures"]] == ["Printed one"]
    assert view["html_figures"] == ["HTML one"]
