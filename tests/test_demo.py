"""The README's main job, `fieldkit demo`, end to end on a small campaign."""

from __future__ import annotations

import re
from html import unescape
from pathlib import Path

import pandas as pd
import pytest

from fieldkit.demo import DemoPaths, run_demo
from fieldkit.sim.scenario import run_simulation
from tests.report.verdict_check import verdict_mismatches


@pytest.mark.slow
def test_demo_builds_ingests_analyses_and_reports(tmp_path: Path) -> None:
    lines: list[str] = []
    report = run_demo(tmp_path, runs=3, n_seeds=1, log=lines.append)
    paths = DemoPaths.under(tmp_path)
    assert (paths.campaign / "manifest.json").exists()
    assert len(list(paths.campaign.glob("*.mcap"))) == 9
    assert report.html.exists()
    assert report.pdf.stat().st_size > 10_000
    names = {p.stem for p in report.tables}
    assert {"table6", "table4", "table4-ideal", "table3", "table3-ideal", "fig5", "fig8"} <= names
    assert {"observer", "observer_detail", "replay_open_loop", "replay_closed_loop"} <= names
    # why the field differs: the identified effects and the waterfall, model to measured
    assert {"gap_effects", "gap_waterfall"} <= names
    waterfall = pd.read_csv(report.out_dir / "tables" / "gap_waterfall.csv")
    assert {"model", "payload", "pump_shortfall", "measured"} <= set(waterfall.columns)
    assert "Why the field differs from the simulation" in report.html.read_text()
    html = report.html.read_text()
    for needle in ("Table 6", "Table 4", "Table 3", "Fig. 8", "Provenance"):
        assert needle in html

    # page one: one verdict line per active controller, each matching tables/statistics.csv
    assert {"verdicts", "statistics", "plan", "exposure"} <= names
    lead = html.split('<div class="lead">', 1)[1].split("</div>", 1)[0]
    lines = [unescape(x) for x in re.findall(r"<p>(.*?)</p>", lead, flags=re.S)]
    assert len(lines) == 2
    stats = pd.read_csv(report.out_dir / "tables" / "statistics.csv")
    assert verdict_mismatches(lines, stats) == []

    # the observer against the campaign's truth, on the design model plus the field effects
    # identified from the recordings: Er of the sprung and the unsprung velocity >= 90 %
    # (issue 15), mean over each controller's runs, every quantity listed per corner
    obs = pd.read_csv(report.out_dir / "tables" / "observer_by_controller.csv")
    vel = obs[obs["quantity"].isin(["sprung velocity", "unsprung velocity"])]
    assert len(vel) == 6
    assert (vel["er_pct"] >= 90.0).all(), vel.to_string()
    assert {"er_fl", "er_fr", "er_rl", "er_rr", "er_wheel_band_pct"} <= set(obs.columns)

    # Table 4's passive row is a plain simulation of the paper preset (one seed here):
    # recompute it independently and compare with the CSV the report wrote.
    t4 = pd.read_csv(report.out_dir / "tables" / "table4.csv", index_col=0)
    passive = run_simulation(road="class-d", controller="passive", seed=0).result
    body_col = next(c for c in t4.columns if "Sprung mass acceleration" in c and "fieldkit" in c
                    and "improvement" not in c)  # fmt: skip
    row = t4.loc["Passive suspension", body_col]  # rows by display name, as in Table 6
    assert float(row) == pytest.approx(passive.rms("body_acc"), rel=1e-3)

    # A second run finds the campaign and skips every unchanged recording.
    again: list[str] = []
    run_demo(tmp_path, runs=3, n_seeds=1, log=again.append)
    assert any("present" in line for line in again)
    assert any("9 skipped" in line for line in again)
