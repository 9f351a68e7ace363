"""Field results and comparison tables against a direct numpy computation (second
implementation), the statistics module's own functions and scipy."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from fieldkit.analysis.field import FieldResults, FieldSettings, analyse_field, improvement_table
from fieldkit.analysis.selection import select_best_runs
from fieldkit.analysis.tables import (
    ComparisonTable,
    field_vs_simulation_notes,
    fig5_comparison,
    fig8_comparison,
    paper_rate_inconsistencies,
    table3_comparison,
    table4_comparison,
)
from fieldkit.core.errors import AnalysisError, FieldkitError
from fieldkit.core.paper import PAPER_VALUES, paper_table
from fieldkit.core.run import Run
from tests.analysis.selection_helpers import synthetic_runs

CH = ("body_acc", "pitch_acc", "roll_acc")


@pytest.fixture(scope="module")
def runs() -> list[Run]:
    return synthetic_runs()


@pytest.fixture(scope="module")
def results(runs: list[Run]) -> FieldResults:
    sel = select_best_runs(runs)
    return analyse_field(runs, sel, settings=FieldSettings(n_resamples=999))


def _np_rms(run: Run, ch: str) -> float:
    x = run.data[ch].to_numpy()
    return float(np.sqrt(np.sum(x**2) / x.size))


def test_table6_equals_direct_numpy(runs: list[Run], results: FieldResults) -> None:
    by_id = {r.meta.run_id: r for r in runs}
    t6 = results.table6()
    for ctrl, rid in results.selected.items():
        for ch in CH:
            assert t6.values[ctrl][ch] == pytest.approx(_np_rms(by_id[rid], ch), rel=1e-12)
    for ctrl in ("bp-ts", "afsa-bp-ts"):
        for ch in CH:
            p = _np_rms(by_id[results.selected["passive"]], ch)
            a = _np_rms(by_id[results.selected[ctrl]], ch)
            assert t6.improvement_pct[ctrl][ch] == pytest.approx(100 * (1 - a / p), rel=1e-10)
    # the synthetic gains (0.91, 0.82) show through the noise: 9 % and 18 % within ~3 points
    assert 5 < t6.improvement_pct["bp-ts"]["body_acc"] < 13
    assert 14 < t6.improvement_pct["afsa-bp-ts"]["body_acc"] < 22


def test_all_runs_statistics_over_valid_runs(runs: list[Run], results: FieldResults) -> None:
    valid = results.runs
    assert "synthetic/passive/03" not in set(valid["run_id"])  # excluded by the selection
    assert len(valid) == 12
    by_id = {r.meta.run_id: r for r in runs}
    passive = [_np_rms(by_id[i], "body_acc") for i in valid[valid.controller == "passive"].run_id]
    afsa = [_np_rms(by_id[i], "body_acc") for i in valid[valid.controller == "afsa-bp-ts"].run_id]
    s = results.summaries.set_index(["controller", "metric"]).loc[("passive", "body_acc")]
    assert s["mean"] == pytest.approx(np.mean(passive), rel=1e-12)
    assert s["std"] == pytest.approx(np.std(passive, ddof=1), rel=1e-12)
    cmp = results.comparison("afsa-bp-ts", "body_acc")
    ref = stats.ttest_ind(passive, afsa, equal_var=False)
    assert cmp.welch.p_value == pytest.approx(ref.pvalue, rel=1e-9)
    expected = (np.mean(passive) - np.mean(afsa)) / np.mean(passive) * 100
    assert cmp.improvement.estimate == pytest.approx(expected, rel=1e-12)
    assert cmp.improvement.low < expected < cmp.improvement.high
    stats_df = results.statistics()
    pairs = set(zip(stats_df.baseline, stats_df.controller, strict=True))
    assert pairs == {("passive", "bp-ts"), ("passive", "afsa-bp-ts"), ("bp-ts", "afsa-bp-ts")}
    assert len(stats_df) == 9


def test_all_runs_table_uses_the_means(results: FieldResults) -> None:
    t = results.all_runs_table()
    means = results.runs.groupby("controller")["rms_roll_acc"].mean()
    assert t.values["bp-ts"]["roll_acc"] == pytest.approx(means["bp-ts"], rel=1e-12)
    assert "n = 4" in t.caption


def test_comfort_table(runs: list[Run], results: FieldResults) -> None:
    from fieldkit.analysis.comfort import comfort

    c = results.comfort_table()
    assert list(c.weighting[:3]) == ["Wk", "We", "We"]
    rid = results.selected["bp-ts"]
    run = {r.meta.run_id: r for r in runs}[rid]
    ref = comfort(run.data["pitch_acc"].to_numpy(), 200.0, "We")
    row = c[(c.controller == "bp-ts") & (c.channel == "pitch_acc")].iloc[0]
    assert row.best_vdv == pytest.approx(ref.vdv, rel=1e-12)
    assert row.best_mtvv == pytest.approx(ref.mtvv, rel=1e-12)


def test_headline_answers_first(results: FieldResults) -> None:
    lines = results.headline()
    assert len(lines) == 2
    assert lines[0].startswith("BP&T-S against Passive suspension")
    assert "95% CI" in lines[1]


def test_deterministic(runs: list[Run], results: FieldResults) -> None:
    again = analyse_field(runs, select_best_runs(runs), settings=FieldSettings(n_resamples=999))
    pd.testing.assert_frame_equal(again.statistics(), results.statistics())
    assert again.table6().to_text() == results.table6().to_text()


def test_comparison_table_forms(results: FieldResults, tmp_path: Path) -> None:
    t6 = results.table6()
    df = t6.to_pandas()
    assert list(df.index) == ["Passive suspension", "BP&T-S", "AFSA-BP&T-S"]
    col = "Sprung mass acceleration RMS [m/s^2] paper"
    assert df.loc["AFSA-BP&T-S", col] == PAPER_VALUES["table6"].values["afsa-bp-ts"]["body_acc"]
    assert math.isnan(
        df.loc["Passive suspension", "Sprung mass acceleration improvement [%] fieldkit"]
    )
    path = t6.to_csv(tmp_path / "t" / "table6.csv")
    back = pd.read_csv(path, index_col=0)
    np.testing.assert_allclose(back.to_numpy(), df.to_numpy(), rtol=1e-5)  # %.6g in the CSV
    text = t6.to_text()
    assert text == str(t6)
    assert "1.831" in text
    assert "18.3" in text
    html_out = t6.to_html()
    assert html_out.count("<tr>") == 5  # two header rows, three controllers


def test_to_html_escapes_everything() -> None:
    t = ComparisonTable.build(
        "x",
        "<b>title</b>",
        {"passive": {"body_acc": 1.0}, "<script>alert(1)</script>": {"body_acc": 0.5}},
        notes=["a & b <i>"],
    )
    out = t.to_html()
    for tag in ("<script>", "<b>", "<i>"):
        assert tag not in out
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in out
    assert "a &amp; b &lt;i&gt;" in out
    assert t.improvement_pct["<script>alert(1)</script>"]["body_acc"] == pytest.approx(50.0)


def test_paper_rates_against_their_printed_values() -> None:
    """The transcribed rates agree with the transcribed values to the printed 0.1 % (0.05
    rounding + 0.0005 of the three-decimal values), except for exactly the four printed
    rates the paper itself gets wrong (a check on the typing and on the notes)."""
    bad = {
        ("table3", "afsa-bp-ts", "roll_acc"),
        ("table4", "bp-ts", "body_acc"),
        ("table4", "afsa-bp-ts", "body_acc"),
        ("table6", "bp-ts", "pitch_acc"),
    }
    found = set()
    for key in ("table3", "table4", "table6"):
        ref = paper_table(key)
        for ctrl, per in ref.improvement_pct.items():
            for ch, rate in per.items():
                p, a = ref.values["passive"][ch], ref.values[ctrl][ch]
                if abs(rate - (p - a) / p * 100) > 0.1:
                    found.add((key, ctrl, ch))
        notes = paper_rate_inconsistencies(key)
        assert len(notes) == sum(k == key for k, _, _ in bad)
    assert found == bad
    t6 = ComparisonTable.build("t", "t", {"passive": {"pitch_acc": 1.0}}, paper="table6")
    assert any("bp-ts pitch_acc: the printed rate 9.5 %" in n for n in t6.notes)
    with pytest.raises(FieldkitError, match=r"table9"):
        paper_table("table9")


def test_field_vs_simulation_notes(results: FieldResults) -> None:
    sim = ComparisonTable.build(
        "table4",
        "Table 4",
        {"passive": {"body_acc": 1.5}, "bp-ts": {"body_acc": 1.6}, "afsa-bp-ts": {"body_acc": 1.0}},
    )
    notes = field_vs_simulation_notes(results.table6(), sim)
    assert any("BP&T-S, sprung mass acceleration" in n and "DISAGREES" in n for n in notes)
    assert any("AFSA-BP&T-S, sprung mass acceleration" in n and "agrees" in n for n in notes)
    assert any(n.startswith("Why field and simulation differ") for n in notes)


def test_improvement_table_and_errors() -> None:
    t = improvement_table({"passive": {"a": 2.0}, "x": {"a": 1.5}})
    assert t.loc["a", "x"] == pytest.approx(25.0)
    with pytest.raises(AnalysisError, match=r"no baseline row 'passive'"):
        improvement_table({"x": {"a": 1.0}})
    with pytest.raises(AnalysisError, match=r"baseline row 'passive' is missing"):
        ComparisonTable.build("t", "t", {"x": {"body_acc": 1.0}})


def test_simulation_table_builders() -> None:
    vals = {
        "passive": {"body_acc": 7.0, "pitch_acc": 4.0, "roll_acc": 2.0},
        "afsa-bp-ts": {"body_acc": 6.3, "pitch_acc": 3.6, "roll_acc": 1.0},
    }
    t3 = table3_comparison(vals, actuator="ideal force actuator")
    assert t3.improvement_pct["afsa-bp-ts"]["roll_acc"] == pytest.approx(50.0)
    assert t3.notes[0] == "Actuator model: ideal force actuator"
    assert any("table3" not in n and "Table 3, afsa-bp-ts roll_acc" in n for n in t3.notes)
    assert "ptp [m/s^2] fieldkit" in t3.to_text()
    t4 = table4_comparison(vals, actuator="valve, 60 L/min")
    assert t4.paper is not None
    assert t4.paper.values["passive"]["body_acc"] == 1.471
    f8 = fig8_comparison({"AFSA-BP": 4.25, "BP": 11.0}, target="held-out optimal factors")
    text = f8.to_text()
    assert "4.2" in text  # one decimal, as the paper prints
    assert "3.9" in text  # the paper's AFSA-BP
    assert "improvement" not in text
    f5 = fig5_comparison({"sprung": 80.123, "unsprung": 82.0})
    df = f5.to_pandas()
    assert df.loc["sprung mass velocity", "Tracking index Er [%] paper"] == 79.22
    assert "80.12" in f5.to_text()
