"""The HTML report: one self-contained file, escaped strings, every table as CSV, provenance.

The ``built`` fixture (``tests/report/conftest.py``) builds one report for the session from
the in-memory campaign of :mod:`tests.report.report_helpers`, so the HTML, PDF and browser
tests share one build (~15 s on one core).
"""

from __future__ import annotations

import base64
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit._version import __version__
from fieldkit.core.errors import ReportError
from fieldkit.report.build import build_report
from fieldkit.report.html import Section, TableBlock, plotly_js, render_html
from fieldkit.report.provenance import collect_provenance
from tests.report.report_helpers import Built

SECTION_KEYS = ["summary", "field", "simulation", "comfort", "quality", "runs", "provenance"]


def test_files_written(built: Built) -> None:
    p = built.paths
    assert p.html.is_file()
    assert p.pdf.is_file()
    names = sorted(t.stem for t in p.tables)
    expected = [t.name for s in built.sections for t in s.tables]
    expected += ["provenance", "provenance_inputs"]
    assert names == sorted(expected)
    assert {"table6", "table6_all_runs", "table4", "selection_scores", "comfort"} <= set(names)
    assert all(t.parent == p.out_dir / "tables" for t in p.tables)
    assert not [f for f in p.out_dir.rglob("*") if f.name.startswith(".fktmp-")]  # atomic


def test_no_external_references(built: Built) -> None:
    bundle = plotly_js()
    assert built.html.count(bundle) == 1  # Plotly.js inlined once (the browser test: no request)
    html = built.html.replace(bundle, "")
    assert "http://" not in html
    assert "https://" not in html
    refs = re.findall(r"""(?:src|href)\s*=\s*["']([^"']*)["']""", html)
    assert refs
    for ref in refs:
        assert ref.startswith(("data:image/png;base64,", "#")), ref[:40]
    assert "<link" not in html
    assert "@import" not in html
    assert "url(" not in html


def test_figures_embedded_as_png(built: Built) -> None:
    srcs = re.findall(
        r'<img (?:class="static" )?src="data:image/png;base64,([A-Za-z0-9+/=]+)"', built.html
    )
    figures = [f for s in built.sections for f in s.figures]
    assert {"fig14", "psd", "attenuation", "fig8"} <= {f.name for f in figures}
    assert len(srcs) == len(figures)  # every figure keeps its PNG (print, no script)
    for s in srcs:
        assert base64.b64decode(s).startswith(b"\x89PNG\r\n\x1a\n")
    charted = {f.name for f in figures if f.chart is not None}
    assert {"fig14", "psd", "attenuation"} <= charted
    for name in charted:
        assert f'<div class="chart" id="chart-{name}" data-chart="chart-data-' in built.html


def test_recording_strings_are_escaped(built: Built) -> None:
    html = built.html
    # the only scripts: chart data (JSON), the Plotly bundle and the report's own script
    tags = re.findall(r"<script\b[^>]*>", html, flags=re.I)
    assert tags.count("<script>") == 2
    assert all(
        re.fullmatch(r'<script type="application/json" id="chart-data-\d+">', t)
        for t in tags
        if t != "<script>"
    )
    assert "<script>alert(" not in html
    assert "&lt;script&gt;alert(" in html
    assert "<b>1.2</b>" not in html
    assert "&lt;b&gt;1.2&lt;/b&gt;" in html


def test_sections_in_order_answer_first(built: Built) -> None:
    ids = re.findall(r'<section id="([a-z]+)"', built.html)
    assert ids == [s.key for s in built.sections] + ["provenance"]
    assert set(SECTION_KEYS) <= set(ids)
    assert ids[0] == "summary"
    summary = built.html.split('<section id="summary"', 1)[1].split("</section>", 1)[0]
    assert "AFSA-BP&amp;T-S lowers sprung-mass RMS by" in summary  # the verdict line
    assert "95 % CI" in summary
    assert "permutation p" in summary  # every p names its test
    assert "direction agrees" in summary  # field vs the given Table 4


def test_table6_csv_matches_the_results(built: Built) -> None:
    csv = pd.read_csv(built.paths.out_dir / "tables" / "table6.csv", index_col=0)
    df = built.field.table6().to_pandas()
    np.testing.assert_allclose(csv.to_numpy(dtype=float), df.to_numpy(dtype=float), rtol=1e-5)
    by_id = {r.meta.run_id: r for r in built.runs}
    x = by_id[built.field.selected["passive"]].data["body_acc"].to_numpy()
    rms = float(np.sqrt(np.mean(x**2)))
    assert f"{rms:.3f}" in built.html


def test_selection_and_quality_tables(built: Built) -> None:
    scores = pd.read_csv(built.paths.out_dir / "tables" / "selection_scores.csv")
    assert set(scores.status) == {"selected", "candidate", "excluded"}
    q = pd.read_csv(built.paths.out_dir / "tables" / "data_quality.csv")
    assert q.metadata.str.contains("<script>", regex=False).any()  # CSV keeps the raw text
    assert "quality error: dropout" in " ".join(q.reason.fillna(""))


def test_provenance(built: Built) -> None:
    html = built.html
    prov = html.split('<section id="provenance"', 1)[1]
    assert __version__ in prov
    assert np.__version__ in prov
    assert "fieldkit report store --out" in prov
    assert "seed: campaign" in prov
    inputs = pd.read_csv(built.paths.out_dir / "tables" / "provenance_inputs.csv")
    assert list(inputs.columns) == ["role", "path", "size_bytes", "sha256"]


def test_render_is_deterministic(built: Built) -> None:
    again = render_html(built.sections, title="Test report", provenance=built.provenance)
    assert again == built.html


def test_provenance_hashes_files(tmp_path: Path) -> None:
    import hashlib

    f = tmp_path / "campaign.toml"
    f.write_bytes(b"name = 'x'\n")
    prov = collect_provenance(files=[(f, "campaign")], command=["x"])
    row = prov.inputs_frame().iloc[0]
    assert row.sha256 == hashlib.sha256(b"name = 'x'\n").hexdigest()
    assert row.size_bytes == 11
    assert row.role == "campaign"
    with pytest.raises(ReportError, match=r"cannot hash input .*missing"):
        collect_provenance(files=[tmp_path / "missing"])


def test_autoescape_and_errors(tmp_path: Path) -> None:
    prov = collect_provenance(command=["x"])
    sec = Section(
        "summary",
        "S <i>",
        paragraphs=("a <b>bold</b> & more",),
        tables=(TableBlock.from_frame("t", pd.DataFrame({"<th>": ["<td>"]}), title="<t>"),),
    )
    html = render_html([sec], title="<title>", provenance=prov)
    for raw in ("<b>bold</b>", "<th><th>", "<i>", "<td><td>"):
        assert raw not in html
    assert "a &lt;b&gt;bold&lt;/b&gt; &amp; more" in html
    assert "&lt;th&gt;" in html
    with pytest.raises(ReportError, match=r"unique keys"):
        render_html([sec, sec], title="x", provenance=prov)
    bad = Section(
        "x", "x", tables=(TableBlock.from_frame("a b", pd.DataFrame({"a": [1]}), title="t"),)
    )
    with pytest.raises(ReportError, match=r"table name 'a b' must be unique"):
        build_report([bad], tmp_path, provenance=prov, pdf_engine="matplotlib")
