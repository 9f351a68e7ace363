"""The HTML report's interactive parts: chart builders, decimation, chart JSON, run panels
and the run-id links of tables, each against an independent computation."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from fieldkit.analysis.spectra import WelchSettings, welch_psd
from fieldkit.core.errors import ReportError
from fieldkit.report.html import RunPanel, Section, TableBlock, link_run_cells, render_html
from fieldkit.report.interactive import (
    MAX_POINTS,
    attenuation_chart,
    chart_json,
    envelope,
    psd_chart,
    time_history_chart,
    uniform_x,
)
from fieldkit.report.provenance import collect_provenance
from fieldkit.report.runs import CHECK_TABLES, runs_section
from tests.report.report_helpers import SCRIPT, Built


def _envelope_by_loop(y: np.ndarray, m: int) -> np.ndarray:
    """Second implementation of the min/max envelope: a plain loop over the buckets."""
    out = []
    for k in range(0, y.size, m):
        b = y[k : k + m]
        ok = np.flatnonzero(np.isfinite(b))
        if not ok.size:
            out += [math.nan, math.nan]
            continue
        i_lo = ok[np.argmin(b[ok])]
        i_hi = ok[np.argmax(b[ok])]
        out += [b[i_lo], b[i_hi]] if i_lo <= i_hi else [b[i_hi], b[i_lo]]
    return np.asarray(out)


@pytest.mark.parametrize("n", [10, 2000, 2001, 9999, 10_000, 123_457])
def test_envelope_matches_a_loop_and_keeps_every_peak(n: int) -> None:
    rng = np.random.default_rng(n)
    y = rng.standard_normal(n).cumsum()
    y[n // 3 : n // 3 + 40] = np.nan  # a dropout
    vals, m = envelope(y, MAX_POINTS)
    assert vals.size <= MAX_POINTS
    if n <= MAX_POINTS:
        assert m == 1
        np.testing.assert_array_equal(vals, y)
        return
    assert m % 2 == 0
    np.testing.assert_array_equal(vals, _envelope_by_loop(y, m))
    assert np.nanmax(vals) == np.nanmax(y)
    assert np.nanmin(vals) == np.nanmin(y)


def test_envelope_grid_is_the_centre_of_each_half_bucket() -> None:
    t0, dt, m = 3.0, 0.005, 8
    n = 10 * m
    t = t0 + dt * np.arange(n)
    halves = t.reshape(-1, m // 2).mean(axis=1)
    g = uniform_x(t0, dt, m)
    np.testing.assert_allclose(g["x0"] + g["dx"] * np.arange(halves.size), halves)
    assert uniform_x(t0, dt, 1) == {"x0": t0, "dx": dt}
    with pytest.raises(ReportError, match="max_points"):
        envelope(np.zeros(10), 1)


def test_chart_json_is_deterministic_rounded_and_script_safe() -> None:
    fig = {
        "layout": {"title": {"text": "</script><script>alert(1)</script> & more"}, "b": True},
        "data": [{"y": np.array([1.23456789, np.nan, np.inf, -0.000123456789, 2.0]), "n": 3}],
    }
    s = chart_json(fig)
    assert s == chart_json(fig)
    assert not {"<", ">", "&"} & set(s)
    back = json.loads(s)
    assert back["data"][0]["y"] == [1.2346, None, None, -0.00012346, 2]
    assert back["layout"]["title"]["text"].startswith("</script>")
    assert s.index('"b"') < s.index('"title"')  # keys sorted
    with pytest.raises(ReportError, match="cannot write a object"):
        chart_json({"x": object()})


def _run_frame(seed: int, n: int = 10_000, fs: float = 200.0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {
            "t": np.arange(n) / fs,
            "body_acc": rng.standard_normal(n),
            "pitch_acc": 0.5 * rng.standard_normal(n),
            "roll_acc": 0.2 * rng.standard_normal(n),
        }
    )


def test_time_history_chart_rows_share_time_and_state_units() -> None:
    runs = {"passive": _run_frame(1), "afsa-bp-ts": _run_frame(2)}
    fig = time_history_chart(runs, order=["passive", "afsa-bp-ts"])
    assert len(fig["data"]) == 6
    for tr in fig["data"]:
        assert tr["type"] == "scatter"  # SVG, not scattergl
        assert tr["xaxis"] == "x"
        assert len(tr["y"]) <= MAX_POINTS
    body = fig["data"][0]
    rms = float(np.sqrt(np.mean(runs["passive"]["body_acc"] ** 2)))
    assert f"RMS {rms:.3g} m/s²" in body["hovertemplate"]
    assert fig["layout"]["yaxis3"]["title"]["text"] == "Roll acc. [rad/s²]"
    assert fig["layout"]["xaxis"]["anchor"] == "y3"
    # the envelope drawn on the grid spans the run
    last = body["x0"] + body["dx"] * (len(body["y"]) - 1)
    assert body["x0"] >= 0.0
    assert 49.9 < last <= 50.0
    with pytest.raises(ReportError, match="no run for 'lqr'"):
        time_history_chart(runs, order=["lqr"])


def test_psd_chart_is_log_log_with_the_spectrum_values() -> None:
    df = _run_frame(3)
    sp = welch_psd(
        df["body_acc"].to_numpy(), 200.0, WelchSettings(), channel="body_acc", unit="m/s^2"
    )
    fig = psd_chart({"body_acc": {"passive": sp}}, f_max_hz=10.0)
    tr = fig["data"][0]
    assert fig["layout"]["xaxis"]["type"] == "log"
    assert fig["layout"]["yaxis"]["type"] == "log"
    keep = (sp.f_hz > 0) & (sp.f_hz <= 10.0)
    np.testing.assert_array_equal(tr["x"], sp.f_hz[keep])
    np.testing.assert_array_equal(tr["y"], sp.psd[keep])
    assert "(m/s²)²/Hz" in tr["hovertemplate"]


def test_attenuation_chart_bars_are_the_all_runs_improvements_with_ci(built: Built) -> None:
    field = built.field
    ctrls = [c for c in field.controllers if c != field.settings.baseline]
    fig = attenuation_chart(field, controllers=ctrls)
    bars = [t for t in fig["data"] if t["type"] == "bar"]
    assert len(bars) == len(ctrls)
    for ctrl, bar in zip(ctrls, bars, strict=True):
        for i, m in enumerate(field.settings.metrics):
            ci = field.comparison(ctrl, m.key).improvement
            assert bar["y"][i] == pytest.approx(ci.estimate)
            assert bar["y"][i] + bar["error_y"]["array"][i] == pytest.approx(ci.high)
            assert bar["y"][i] - bar["error_y"]["arrayminus"][i] == pytest.approx(ci.low)
    with pytest.raises(ReportError, match="no active controller"):
        attenuation_chart(field, controllers=[field.settings.baseline])


def test_runs_section_has_a_panel_per_run_with_its_checks(built: Built) -> None:
    runs, sel = built.runs, built.selection
    obs = pd.DataFrame(
        {
            "run": [r.meta.run_id for r in runs],
            "controller": "x",
            "er_sprung_pct": 80.0,
            "error": "",
        }
    )
    checks = Section(
        "checks", "c", tables=(TableBlock.from_frame("observer", obs, title="observer"),)
    )
    sec = runs_section(runs, sel, built.field, checks=checks)
    assert sec is not None
    assert sec.html_only
    assert sorted(p.run_id for p in sec.runs) == sorted(r.meta.run_id for r in runs)
    excluded = set(sel.excluded)
    assert excluded
    assert excluded <= {p.run_id for p in sec.runs}
    scores = sel.to_pandas().set_index("run_id")
    for p in sec.runs:
        assert p.replay == {CHECK_TABLES["observer"]: {"er_sprung_pct": 80.0}}
        assert p.chart is not None
        assert all(len(t["y"]) <= MAX_POINTS for t in p.chart["data"])
        if p.run_id not in excluded:
            assert p.scores["total"] == pytest.approx(scores.at[p.run_id, "total"])
            speed = scores.at[p.run_id, "speed_mean_mps"]
            assert p.summary["speed mean [m/s]"] == pytest.approx(speed)
    hostile = next(p for p in sec.runs if "operator_notes" in p.summary.get("metadata", {}))
    assert hostile.summary["metadata"]["operator_notes"] == SCRIPT
    assert sec.tables[0].run_column == "run_id"


def test_run_ids_link_to_their_panels_and_stay_escaped() -> None:
    rid = 'a/<b>"x"/01'
    frame = pd.DataFrame({"n": [1, 2], "run_id": [rid, "other"]})
    t = TableBlock.from_frame("t", frame, title="t", run_column="run_id")
    panel = RunPanel(rid, "passive", True, {"x": 1})
    out = link_run_cells(t.html, "run_id", {rid: panel.anchor})
    assert panel.anchor == "run-a--b--x--01"
    assert '<a class="run-link" href="#run-a--b--x--01">a/&lt;b&gt;"x"/01</a>' in out
    assert "<td>other</td>" in out  # no panel: no link
    with pytest.raises(ReportError, match="run_column 'nope'"):
        TableBlock.from_frame("t", frame, title="t", run_column="nope")
    # two runs whose ids map to one anchor get distinct panel ids
    twin = RunPanel("a-<b>-x--01", "passive", True, {})
    sec = Section("runs", "Runs", tables=(t,), runs=(panel, twin))
    html = render_html([sec], title="t", provenance=collect_provenance(command=["x"]))
    ids = re.findall(r'<details class="run-panel" id="([^"]+)"', html)
    assert ids == ["run-a--b--x--01", "run-a--b--x--01-2"]
    assert html.count('href="#run-a--b--x--01"') == 1
