"""Page one: the verdict lines, the verdict table, the figure, the trust line and the plan,
on a 2-runs-per-controller campaign (n too small) and on a 5-run one (runs excluded)."""

from __future__ import annotations

import re
from dataclasses import dataclass

import pytest

from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field
from fieldkit.analysis.selection import SelectionResult, select_best_runs
from fieldkit.core.paper import paper_table
from fieldkit.core.run import Run
from fieldkit.report.html import Section
from fieldkit.report.summary import exclusion_reason, plan_block, summary_section
from tests.analysis.selection_helpers import synthetic_runs
from tests.report.verdict_check import parse_verdict, verdict_mismatches


@dataclass(frozen=True)
class Page:
    runs: list[Run]
    selection: SelectionResult
    field: FieldResults
    section: Section


@pytest.fixture(scope="module")
def campaign() -> list[Run]:
    """The 5-run campaign; its runs 0 and 1 are the 2-run campaign (each run is seeded by
    its controller and index)."""
    return synthetic_runs(n_per_controller=5)


def _page(runs: list[Run]) -> Page:
    sel = select_best_runs(runs)
    field = analyse_field(runs, sel, settings=FieldSettings(n_resamples=999))
    return Page(runs, sel, field, summary_section(runs, sel, field))


@pytest.fixture(scope="module")
def two(campaign: list[Run]) -> Page:
    return _page([r for r in campaign if r.meta.run_index < 2])


@pytest.fixture(scope="module")
def five(campaign: list[Run]) -> Page:
    return _page(campaign)


def _all_text(s: Section) -> list[str]:
    out = [*s.lead, *s.paragraphs, *s.bullets]
    for t in s.tables:
        out += [t.title, t.caption]
    for f in s.figures:
        out += [f.title, f.caption]
    return out


P_SHOWN = re.compile(r"(?:(\S+)\s+)?\bp\s*(?:[=<]|is\b)")


def _bare_p(texts: list[str]) -> list[str]:
    """Every p in the texts whose preceding words do not name a test."""
    bad = []
    for text in texts:
        for m in P_SHOWN.finditer(text):
            before = text[max(0, m.start() - 40) : m.end()]
            if not re.search(r"permutation|Welch", before):
                bad.append(before)
    return bad


def test_two_runs_say_n_too_small(two: Page) -> None:
    s = two.section
    assert s.key == "summary"
    assert len(s.lead) == 2  # one line per active controller: sprung-mass RMS
    for line in s.lead:
        assert "n too small to reach significance" in line
        assert "smallest attainable permutation p = 0.33 with 2 + 2 runs" in line
        assert "indicative 95 % CI" in line
        assert "best-matched run" in line
    trust = s.paragraphs[0]
    assert "n is too small for the permutation test to reach significance" in trust
    assert "smallest attainable permutation p is 0.33 with 2 + 2 runs" in trust
    assert "indicative" in trust
    verdicts = next(t for t in s.tables if t.name == "verdicts").frame
    assert set(verdicts["decision"]) == {"n too small"}
    assert set(verdicts["test"]) == {"permutation"}
    assert (verdicts["p_min"] > 0.33).all()


def test_every_p_names_its_test(two: Page, five: Page) -> None:
    for page in (two, five):
        texts = _all_text(page.section) + page.field.headline()
        texts += [v.text for v in page.field.verdicts()]
        assert _bare_p(texts) == []
        assert any("permutation p" in t for t in texts)


def test_verdict_lines_match_statistics(two: Page, five: Page) -> None:
    for page in (two, five):
        stats = page.field.statistics()
        lines = [v.text for v in page.field.verdicts()]
        assert len(lines) == 6
        assert verdict_mismatches(lines, stats) == []
        assert verdict_mismatches(page.section.lead, stats) == []


def test_verdict_check_catches_a_wrong_number(five: Page) -> None:
    line = five.section.lead[0]
    v = parse_verdict(line)
    wrong = line.replace(f"by {abs(v['improvement_pct']):.1f} %", "by 99.9 %")
    assert verdict_mismatches([wrong], five.field.statistics())


def test_verdict_table_beside_best_matched_and_paper(five: Page) -> None:
    t = next(t for t in five.section.tables if t.name == "verdicts")
    df = t.frame
    assert list(df.columns) == [
        "controller",
        "axis",
        "improvement [%]",
        "CI low [%]",
        "CI high [%]",
        "CI method",
        "n",
        "test",
        "p",
        "p_min",
        "decision",
        "best-matched [%]",
        "paper Table 6 [%]",
    ]
    t6 = five.field.table6()
    row = df[(df.controller == "AFSA-BP&T-S") & (df.axis == "pitch RMS")].iloc[0]
    assert row["best-matched [%]"] == t6.improvement_pct["afsa-bp-ts"]["pitch_acc"]
    assert (
        row["paper Table 6 [%]"] == paper_table("table6").improvement_pct["afsa-bp-ts"]["pitch_acc"]
    )
    assert row["n"] == "4 + 4"
    assert row["CI method"] == "bootstrap BCa, indicative"
    assert t.key_columns == ("controller", "axis")
    pf = t.print_frame
    assert pf is not None
    assert "permutation p" in pf.columns
    assert pf["95% CI [%]"].iloc[0] == (
        f"{df['CI low [%]'].iloc[0]:.1f} to {df['CI high [%]'].iloc[0]:.1f}"
    )


def test_trust_line_counts_exclusions(five: Page) -> None:
    trust = five.section.paragraphs[0]
    assert trust.startswith("3 of 15 runs excluded: 1 incomplete, 1 quality error (1 dropout), ")
    assert "1 speed off target" in trust
    assert "controller-axis pairs" in trust  # against the plan


def test_trust_line_no_exclusion(two: Page) -> None:
    assert two.section.paragraphs[0].startswith("No run of 6 excluded")
    assert [r.meta.run_id for r in two.runs] == [
        r.meta.run_id for r in synthetic_runs(n_per_controller=2)
    ]


def test_exclusion_kinds() -> None:
    assert exclusion_reason("quality error: dropout (/imu): x; bridged") == "quality error"
    assert exclusion_reason("mean speed 3.3 m/s is off the target") == "speed off target"
    assert exclusion_reason("missing channel(s) body_acc") == "missing channel"
    assert exclusion_reason("weird: thing") == "weird"


def test_figure_static_and_interactive(five: Page) -> None:
    (fig,) = five.section.figures
    assert fig.name == "summary_improvement"
    assert fig.png.startswith(b"\x89PNG")
    assert fig.chart is not None
    bars = [tr for tr in fig.chart["data"] if tr["type"] == "bar"]
    assert len(bars) == 2
    verdicts = {(v.controller, v.label): v for v in five.field.verdicts()}
    afsa = next(b for b in bars if b["name"].startswith("AFSA"))
    v = verdicts[("afsa-bp-ts", "sprung-mass RMS")]
    i = afsa["x"].index("sprung-mass RMS")
    assert afsa["y"][i] == pytest.approx(v.improvement_pct)
    assert afsa["error_y"]["array"][i] == pytest.approx(v.ci_high_pct - v.improvement_pct)
    assert afsa["error_y"]["arrayminus"][i] == pytest.approx(v.improvement_pct - v.ci_low_pct)
    assert fig.chart["layout"]["barmode"] == "group"


def test_plan_table(five: Page, two: Page) -> None:
    assert "plan" not in [t.name for t in five.section.tables]  # page one: the trust line
    block = plan_block(five.field)
    assert block is not None
    assert block.print_frame is not None
    plan = block.frame
    with_plan = summary_section(five.runs, five.selection, five.field, include_plan=True)
    assert [t.name for t in with_plan.tables] == ["verdicts", "plan"]
    assert plan_block(two.field) is not None  # 2 runs per controller: a spread
    assert len(plan) == 6
    assert "runs for CI +-2 pts" in plan.columns
    assert "runs for 80% power at 5 pts" in plan.columns
    assert all(str(x).isdigit() or str(x).startswith(">") for x in plan["runs for CI +-2 pts"])
