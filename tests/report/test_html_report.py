"""The HTML report: one self-contained file, escaped strings, every table as CSV, provenance.

:func:`built_report` builds one report from the in-memory campaign of
``tests/analysis/test_selection.py`` (plus a run whose metadata holds ``<script>``) and caches
it for the session, so the HTML, PDF and browser tests share one build (~15 s on one core).
"""

from __future__ import annotations

import atexit
import base64
import functools
import re
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "analysis"))
from tests.analysis.test_selection import _road, make_run, synthetic_runs

from fieldkit._version import __version__
from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.selection import SelectionResult, select_best_runs
from fieldkit.analysis.tables import ComparisonTable
from fieldkit.core.errors import ReportError
from fieldkit.core.run import Run
from fieldkit.report.build import ReportPaths, build_report, field_report_sections
from fieldkit.report.html import FigureBlock, Section, TableBlock, render_html
from fieldkit.report.provenance import Provenance, collect_provenance

SCRIPT = '<script>alert("pwned")</script>'
SECTION_KEYS = ["summary", "field", "simulation", "comfort", "quality", "provenance"]


@dataclass(frozen=True)
class Built:
    paths: ReportPaths
    runs: list[Run]
    selection: SelectionResult
    field: FieldResults
    sections: list[Section]
    provenance: Provenance
    html: str


def _campaign() -> list[Run]:
    runs = synthetic_runs(n_per_controller=4)
    hostile = make_run(
        "bp-ts",
        9,
        road=_road(7),
        seed=99,
        noise=0.4,
        speed_error=0.03,
        extra={"operator_notes": SCRIPT, "firmware": "<b>1.2</b> & co"},
    )
    return [*runs, hostile]


@functools.lru_cache(maxsize=1)
def built_report() -> Built:
    """The shared report (built once per test session; removed at exit)."""
    out = Path(tempfile.mkdtemp(prefix="fieldkit-report-test-"))
    atexit.register(shutil.rmtree, out, ignore_errors=True)
    runs = _campaign()
    sel = select_best_runs(runs)
    field = analyse_field(runs, sel, settings=FieldSettings(n_resamples=999))
    table4 = ComparisonTable.build(
        "table4",
        "Table 4 - class D, 20 km/h (test values)",
        {
            "passive": {"body_acc": 1.47, "pitch_acc": 1.53, "roll_acc": 0.43},
            "bp-ts": {"body_acc": 1.30, "pitch_acc": 1.40, "roll_acc": 0.30},
            "afsa-bp-ts": {"body_acc": 1.20, "pitch_acc": 1.35, "roll_acc": 0.28},
        },
        paper="table4",
    )
    fig = Figure(figsize=(3, 2))
    fig.subplots().plot([0, 1], [1, 0])
    sim_fig = FigureBlock.from_figure("fig8", fig, title="Fig. 8 (test)", caption="a line")
    sections = field_report_sections(
        runs, sel, field, simulation_tables=[table4], simulation_figures=[sim_fig]
    )
    prov = collect_provenance(
        runs=runs,
        parameters={"field settings": field.settings},
        seeds={"campaign": 7, "field statistics": 0},
        command=["fieldkit", "report", "store", "--out", str(out)],
    )
    paths = build_report(sections, out, provenance=prov, title="Test report")
    return Built(paths, runs, sel, field, sections, prov, paths.html.read_text("utf-8"))


@pytest.fixture(scope="module")
def built() -> Built:
    return built_report()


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
    html = built.html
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
    srcs = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', built.html)
    assert len(srcs) == 4  # Fig. 14, PSD, attenuation, the simulation figure
    for s in srcs:
        assert base64.b64decode(s).startswith(b"\x89PNG\r\n\x1a\n")


def test_recording_strings_are_escaped(built: Built) -> None:
    html = built.html
    assert "<script" not in html.lower()
    assert "&lt;script&gt;alert(" in html
    assert "<b>1.2</b>" not in html
    assert "&lt;b&gt;1.2&lt;/b&gt;" in html


def test_sections_in_order_answer_first(built: Built) -> None:
    ids = re.findall(r'<section id="([a-z]+)"', built.html)
    assert ids == SECTION_KEYS
    summary = built.html.split('<section id="summary"', 1)[1].split("</section>", 1)[0]
    assert "AFSA-BP&amp;T-S against Passive suspension, mean RMS improvement" in summary
    assert "95% CI" in summary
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
