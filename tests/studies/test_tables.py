"""Tests of the controller studies (Fig. 8, Tables 3-4), the registry names of the peers and
the determinism of training."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.control.fuzzy import ClassicAlpha
from fieldkit.control.linear import Lqr, Skyhook
from fieldkit.control.registry import get_controller
from fieldkit.control.training import AfsaHyper, BpHyper, PsoHyper, TrainHyper, TrainingData, train
from fieldkit.core.errors import ParameterError
from fieldkit.core.paper import paper_table
from fieldkit.core.signals import BODY_SIGNALS
from fieldkit.plant.params import get_preset
from fieldkit.plant.road import make_wheel_inputs, table3_inputs
from fieldkit.sim.engine import simulate
from fieldkit.studies import tables as studies

PLANT = get_preset("paper")
SMALL = TrainHyper(
    afsa=AfsaHyper(population=6, iterations=4),
    pso=PsoHyper(particles=6, iterations=4),
    bp=BpHyper(iterations=10),
    batch=60,
)
"""Hyper-parameters small enough for a test (a few hundred cost evaluations)."""


def _data(n: int = 300, seed: int = 5) -> TrainingData:
    rng = np.random.default_rng(seed)
    x = rng.uniform(-5.0, 5.0, (n, 2))
    t = ClassicAlpha(0.4, 0.1, 0.6, 0.2)(x[:, 0], x[:, 1])
    return TrainingData.from_samples(x, t, description={"source": "test"})


def test_table4_passive_row_is_a_direct_simulation() -> None:
    """The passive row is the RMS of a plain simulate() on the same road (seed 0), and the
    LQR row's effort is the effort of its own run: the study adds nothing of its own."""
    tab = studies.comparison_study(
        ["lqr"], table="table4", actuator="ideal", n_seeds=1, duration_s=3.0
    )
    road = make_wheel_inputs("class-d", 20.0 / 3.6, 3.0, seed=0, convention="paper")
    direct = simulate(PLANT, road, None, actuator="ideal")
    np.testing.assert_array_equal(tab.values["passive"][0], [direct.rms(s) for s in BODY_SIGNALS])
    lqr_run = simulate(PLANT, road, get_controller("lqr", actuator="ideal"), actuator="ideal")
    assert tab.effort["lqr"]["rms_force_n"] == pytest.approx(
        float(np.sqrt(np.mean(lqr_run.act_force_n**2, axis=0)).mean()), rel=1e-12
    )
    defl = lqr_run.deflection_m
    assert tab.effort["lqr"]["rms_defl_m"] == pytest.approx(
        float(np.sqrt(np.mean(defl**2, axis=0)).mean()), rel=1e-12
    )
    assert tab.effort["lqr"]["max_defl_m"] == float(np.max(np.abs(defl)))
    assert tab.effort["lqr"]["rms_tyre_dyn_n"] == pytest.approx(
        float(np.sqrt(np.mean(lqr_run.tyre_force_dyn_n**2, axis=0)).mean()), rel=1e-12
    )
    df = tab.to_pandas()
    assert list(df.index) == ["passive", "lqr"]
    assert df.loc["passive", "body_acc_improvement_pct"] == 0.0
    assert df.loc["passive", "rms_force_n"] == 0.0  # passive: no active force at all
    # the paper's numbers come from fieldkit.analysis.tables, not typed in twice
    assert (
        df.loc["passive", "roll_acc_paper"] == paper_table("table4").values["passive"]["roll_acc"]
    )
    assert np.isnan(df["roll_acc_paper"].to_numpy(dtype=float)[1])  # the paper has no LQR row
    j = df["j_eq12"].to_numpy(dtype=float)
    assert j[1] < j[0]
    assert any("best J" in n for n in df.attrs["notes"])
    assert "ideal" in str(tab)


def test_table3_uses_the_obstacle_of_the_road_module() -> None:
    """Table 3 is ptp over the first 10 s of table3_inputs(): checked against a direct run."""
    tab = studies.comparison_study({}, table="table3", actuator="ideal")
    direct = simulate(PLANT, table3_inputs(), None, actuator="ideal")
    want = [direct.ptp(s, 0.0, 10.0) for s in BODY_SIGNALS]
    np.testing.assert_array_equal(tab.values["passive"][0], want)
    assert tab.seeds == ()
    report = tab.to_report_table()
    assert report.name == "table3_ideal"


def test_study_argument_errors() -> None:
    with pytest.raises(ParameterError, match="unknown table 'table5'"):
        studies.comparison_study({}, table="table5")
    with pytest.raises(ParameterError, match="at least one road seed"):
        studies.comparison_study({}, n_seeds=0)
    with pytest.raises(ParameterError, match="at least one seed"):
        studies.fig8_study(_data(), seeds=())


def test_fig8_study_structure_and_determinism() -> None:
    data = _data()
    res = studies.fig8_study(data, seeds=(0, 1), hyper=SMALL)
    again = studies.fig8_study(data, seeds=(0, 1), hyper=SMALL)
    for m in ("bp", "afsa", "pso-bp", "afsa-bp"):
        np.testing.assert_array_equal(res.histories[m], again.histories[m])
    # AFSA alone: its iterations; hybrids: global phase then BP; BP: its steps
    assert res.histories["afsa"].shape == (2, 4)
    assert res.histories["afsa-bp"].shape == (2, 14)
    assert res.histories["bp"].shape == (2, 10)
    df = res.to_pandas()
    assert df.loc["afsa-bp", "paper_pct"] == paper_table("fig8").values["AFSA-BP"]["error_rate"]
    assert set(df["rank"]) <= {1, 2, 3, 4}
    assert "error rate" in df.attrs["error_rate_definition"]
    curves = res.curves()
    assert np.all(curves["min_pct"] <= curves["median_pct"])
    assert np.all(curves["median_pct"] <= curves["max_pct"])


@pytest.mark.parametrize("method", ["bp", "afsa-bp", "pso-bp"])
def test_training_is_deterministic_to_the_byte(method: str) -> None:
    """Same seed, same bytes; another seed, another network."""
    data = _data()
    a = train(method, 11, data, SMALL)
    b = train(method, 11, data, SMALL)
    c = train(method, 12, data, SMALL)
    assert a.theta.tobytes() == b.theta.tobytes()
    assert a.error_rate_pct.tobytes() == b.error_rate_pct.tobytes()
    assert a.theta.tobytes() != c.theta.tobytes()


@pytest.mark.parametrize("actuator", ["ideal", "valve"])
def test_registry_builds_the_linear_peers(actuator: str) -> None:
    sky = get_controller("skyhook", actuator=actuator)
    lqr = get_controller("lqr", actuator=actuator, plant=PLANT)
    assert isinstance(sky, Skyhook)
    assert isinstance(lqr, Lqr)
    # ideal: the peers' own start-up guard 4 Ps*A2; valve: the cylinder capacity Ps*A2
    want = PLANT.actuator.max_force_n * (4.0 if actuator == "ideal" else 1.0)
    assert sky.f_max_n == want
    assert lqr.f_max_n == want


def test_command_line_writes_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from fieldkit.cli import main

    out = tmp_path / "t4.csv"
    rc = main(
        ["study", "table4", "--actuator", "ideal", "--seeds", "1", "--controllers", "skyhook",
         "--out", str(out)]
    )  # fmt: skip
    assert rc == 0
    frame = pd.read_csv(out, index_col="controller")
    assert list(frame.index) == ["passive", "skyhook"]
    assert "table4" in capsys.readouterr().out
    assert main(["study", "table4", "--controllers", "pid", "--seeds", "1"]) == 2
    assert "unknown controller 'pid'" in capsys.readouterr().err


@pytest.mark.parametrize(("model", "actuator"), [("afsa-bp-ts-2in", "ideal"),
                                                 ("afsa-bp-ts", "ideal"),
                                                 ("afsa-bp-ts-2in", "valve")])  # fmt: skip
def test_fig8_data_is_the_record_the_shipped_models_learnt(model: str, actuator: str) -> None:
    """fig8_data rebuilds the training record of a shipped model from its provenance; its
    description (and so its sample counts) is the one stored in that model, so Fig. 8 is
    trained on the same samples. ``afsa-bp-ts-2in`` on the valve is the default itself."""
    from fieldkit.control import model_io
    from fieldkit.control.registry import default_path

    data = studies.fig8_data(actuator, model)
    path = default_path(model, actuator)
    _, prov = model_io.load_with_provenance(
        path if path.exists() else default_path("afsa-bp-ts", actuator)
    )
    assert prov["tuning"]["structure"] == ("full-state" if model == "afsa-bp-ts" and
                                           actuator == "ideal" else "two-input")  # fmt: skip
    assert data.description == prov["data"]
    assert len(data.x_train) == prov["data"]["n_train"]
    with pytest.raises(ParameterError, match="unknown actuator 'magic'"):
        studies.fig8_data("magic")


def test_table4_settled_rms_is_the_rms_after_the_start_up() -> None:
    tab = studies.comparison_study(["skyhook"], actuator="ideal", n_seeds=1, duration_s=6.0)
    assert set(tab.settled) == {"passive", "skyhook"}
    road = studies.table_roads("table4", PLANT, 1, 6.0)[0]
    direct = simulate(PLANT, road, get_controller("skyhook", actuator="ideal", plant=PLANT),
                      actuator="ideal")  # fmt: skip
    want = [direct.rms(s, studies.SETTLE_S, None) for s in BODY_SIGNALS]
    np.testing.assert_allclose(tab.settled["skyhook"][0], want, rtol=1e-12)
    imp = tab.settled_improvement_pct()
    np.testing.assert_allclose(imp["passive"], 0.0, atol=1e-12)
    ref = tab.settled["passive"][0]
    np.testing.assert_allclose(imp["skyhook"], 100.0 * (1.0 - np.asarray(want) / ref), rtol=1e-12)


def test_paired_j_is_the_per_road_difference_of_j() -> None:
    rng = np.random.default_rng(1)
    a = rng.uniform(0.5, 1.0, (8, 3))
    b = a + rng.normal(0.02, 0.01, (8, 3))
    res = studies.StudyResult("table4", "ideal", {"passive": a + 1, "afsa-bp-ts": a, "bp-ts": b},
                              {}, tuple(range(8)))  # fmt: skip
    pj = res.paired_j("afsa-bp-ts", "bp-ts")
    d = a.sum(axis=1) - b.sum(axis=1)
    assert pj["mean_diff"] == pytest.approx(float(d.mean()))
    assert pj["ci_low"] < pj["mean_diff"] < pj["ci_high"]
    assert pj["p_value"] == pytest.approx(2.0 / 2**8)  # every road favours a: p = 2 / 2^8


def test_table_rows_show_the_two_input_form_beside_a_full_state_default() -> None:
    ideal = studies.table_controllers("ideal")
    assert ideal.index("afsa-bp-ts-2in") == ideal.index("afsa-bp-ts") + 1
    assert studies.table_controllers("valve") == studies.TABLE_CONTROLLERS
