"""Best-matched run selection: planted best runs, planted bad runs, determinism, alignment.

The campaign is built in memory by :mod:`tests.analysis.selection_helpers` (planted best
runs at index 2, planted bad runs; see its docstring).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pandas as pd
import pytest

from fieldkit.analysis.selection import (
    COMPONENTS,
    SelectionCriteria,
    SelectionWeights,
    _sliding_pearson,
    select_best_runs,
)
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
from tests.analysis.selection_helpers import SCALES, make_run, road_responses, synthetic_runs


@pytest.fixture(scope="module")
def campaign() -> list[Run]:
    return synthetic_runs()


@pytest.fixture(scope="module")
def result(campaign: list[Run]):  # type: ignore[no-untyped-def]
    return select_best_runs(campaign)


def test_selects_the_planted_best_run(result) -> None:  # type: ignore[no-untyped-def]
    assert dict(result.selected) == {
        "passive": "synthetic/passive/02",
        "afsa-bp-ts": "synthetic/afsa-bp-ts/02",
        "bp-ts": "synthetic/bp-ts/02",
    }
    assert list(result.selected) == ["passive", "afsa-bp-ts", "bp-ts"]  # passive first


def test_excludes_the_planted_bad_runs_with_reasons(result) -> None:  # type: ignore[no-untyped-def]
    ex = result.excluded
    assert set(ex) == {"synthetic/passive/03", "synthetic/bp-ts/04", "synthetic/afsa-bp-ts/04"}
    assert ex["synthetic/passive/03"].startswith("quality error: dropout (/imu)")
    assert re.search(
        r"mean speed 3\.3\d\d m/s is off the target 4\.167 m/s by more than 10%",
        ex["synthetic/bp-ts/04"],
    )
    assert "completeness 0.40 below 0.80" in ex["synthetic/afsa-bp-ts/04"]
    assert not set(ex) & set(result.similarity.index)  # not similarity references either
    table = result.to_pandas()
    assert table.loc[table["status"] == "excluded", "total"].isna().all()


def test_other_road_loses_on_similarity_alone(result) -> None:  # type: ignore[no-untyped-def]
    t = result.to_pandas().set_index("run_id")
    odd, best = t.loc["synthetic/passive/00"], t.loc["synthetic/passive/02"]
    env = ["score_speed_mean", "score_speed_spread", "score_oil_temperature", "score_quality"]
    assert_env_equal = np.allclose(odd[env].astype(float), best[env].astype(float))
    assert assert_env_equal
    assert odd["similarity_r"] < 0.2 < 0.8 < best["similarity_r"]
    assert odd["status"] == "candidate"


def test_score_table_shows_every_component_and_weight(result) -> None:  # type: ignore[no-untyped-def]
    t = result.to_pandas()
    for comp in COMPONENTS:
        assert f"score_{comp}" in t.columns
    w = result.weights_table()
    assert list(w["component"]) == list(COMPONENTS)
    assert w["normalised_weight"].sum() == pytest.approx(1.0, abs=1e-15)
    ok = t[t["status"] != "excluded"]
    norm = result.weights.normalised()
    recomputed = sum(norm[c] * ok[f"score_{c}"] for c in COMPONENTS)
    np.testing.assert_allclose(ok["total"], recomputed, rtol=0, atol=1e-15)
    assert set(ok["rank"]) >= {1}
    sel = t[t["status"] == "selected"]
    assert (sel["rank"] == 1).all()


def test_deterministic_and_independent_of_input_order(campaign: list[Run], result) -> None:  # type: ignore[no-untyped-def]
    shuffled = list(campaign)
    np.random.default_rng(3).shuffle(shuffled)  # type: ignore[arg-type]
    again = select_best_runs(shuffled)
    pd.testing.assert_frame_equal(again.to_pandas(), result.to_pandas())
    pd.testing.assert_frame_equal(again.similarity, result.similarity)
    assert dict(again.selected) == dict(result.selected)


def test_ties_are_broken_by_run_id() -> None:
    road = road_responses(1)
    a = make_run("passive", 5, road=road, seed=11)
    b = dataclasses.replace(a.meta, run_id="synthetic/passive/01", run_index=1)
    twin = Run(b, a.data.copy())
    other = make_run("passive", 3, road=road, seed=12, noise=0.4, speed_error=0.03)
    res = select_best_runs([a, twin, other])
    assert res.selected["passive"] == "synthetic/passive/01"
    t = res.to_pandas().set_index("run_id")
    assert t.loc["synthetic/passive/01", "total"] == pytest.approx(
        t.loc["synthetic/passive/05", "total"], abs=1e-12
    )  # equal up to round-off: a tie


def test_lag_recovers_the_start_offset() -> None:
    road = road_responses(2)
    a = make_run("passive", 0, road=road, start_offset_m=3.0, seed=1)
    b = make_run("bp-ts", 0, road=road, start_offset_m=-1.5, seed=2, speed_error=0.04)
    res = select_best_runs([a, b])
    step = res.criteria.distance_step_m
    # a at travelled distance d sits at road position 3.0 + d, b at -1.5 + d': d' = d + 4.5
    assert res.offset_to("synthetic/bp-ts/00", "synthetic/passive/00") == pytest.approx(
        4.5, abs=step
    )
    assert res.offset_to("synthetic/passive/00", "synthetic/bp-ts/00") == pytest.approx(
        -4.5, abs=step
    )


def test_similarity_is_blind_to_amplitude() -> None:
    """Selection must not reward a low RMS: halving a run's signals leaves its score."""
    road = road_responses(3)
    runs = [make_run("passive", i, road=road, seed=i, noise=0.2) for i in range(3)]
    base = select_best_runs(runs).to_pandas().set_index("run_id")
    half = runs[1].data.copy()
    for ch in SCALES:
        half[ch] *= 0.5
    runs[1] = Run(runs[1].meta, half)
    scaled = select_best_runs(runs).to_pandas().set_index("run_id")
    np.testing.assert_allclose(scaled["total"], base["total"], rtol=1e-12)


def test_sliding_pearson_matches_corrcoef() -> None:
    rng = np.random.default_rng(0)
    b = np.cumsum(rng.standard_normal(300))
    a = b[40:240] + 0.3 * rng.standard_normal(200)
    b2 = -2.0 * b[::-1]  # a second channel, scored on its own row
    a2 = b2[10:210] + 0.1 * rng.standard_normal(200)
    r = _sliding_pearson(np.vstack([a, a2]), np.vstack([b, b2]))
    assert r.shape == (2, b.size - a.size + 1)
    for row, (x, y) in zip(r, ((a, b), (a2, b2)), strict=True):
        ref = [np.corrcoef(x, y[k : k + x.size])[0, 1] for k in range(y.size - x.size + 1)]
        np.testing.assert_allclose(row, ref, rtol=0, atol=1e-10)  # FFT round-off only
    assert int(np.argmax(r[0])) == 40
    assert int(np.argmax(r[1])) == 10


def test_missing_oil_temperature_scores_zero_with_a_note() -> None:
    road = road_responses(4)
    runs = [make_run("passive", i, road=road, seed=i) for i in range(2)]
    runs.append(make_run("passive", 2, road=road, seed=2, oil_degc=None))
    t = select_best_runs(runs).to_pandas().set_index("run_id")
    row = t.loc["synthetic/passive/02"]
    assert row["score_oil_temperature"] == 0.0
    assert "oil temperature not logged" in row["notes"]


def test_errors() -> None:
    with pytest.raises(ParameterError, match=r"SelectionWeights.similarity must be finite"):
        SelectionWeights(similarity=-1.0)
    with pytest.raises(ParameterError, match=r"at least one weight"):
        SelectionWeights(*(0.0,) * len(COMPONENTS))
    with pytest.raises(ParameterError, match=r"band_hz must be 0 < low < high"):
        SelectionCriteria(band_hz=(5.0, 0.5))
    road = road_responses(5)
    a = make_run("passive", 0, road=road)
    with pytest.raises(AnalysisError, match=r"occur more than once"):
        select_best_runs([a, a])
    with pytest.raises(AnalysisError, match=r"controller 'lqr' has no run that passes"):
        select_best_runs([a], controllers=["passive", "lqr"])
    bad = Run(a.meta, a.data.drop(columns=["roll_acc"]))
    res = select_best_runs([bad, make_run("bp-ts", 0, road=road)])
    assert "missing channel(s) roll_acc" in res.excluded["synthetic/passive/00"]
    assert "passive" not in res.selected
    assert math.isnan(res.to_pandas().set_index("run_id").loc["synthetic/passive/00", "total"])
