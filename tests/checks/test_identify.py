"""The field effects identified from recordings (fieldkit.checks.identify) against the
campaign's truth, the closed forms of the pieces and the engine's own valve chain."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from fieldkit.campaign.plan import CampaignPlan, FieldVehiclePlan, default_plan
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.checks import identify as ident
from fieldkit.checks.identify import (
    IdentifiedVehicle,
    IdentifySettings,
    identify_effects,
    identify_run,
)
from fieldkit.control.registry import get_controller
from fieldkit.core.signals import CORNERS
from fieldkit.ingest.batch import ingest_directory
from fieldkit.plant.field import EFFECT_NAMES, FieldEffects, with_payload
from fieldkit.plant.params import PlantParams, get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.plant.strut import gas_force_dynamic, pack_strut
from fieldkit.sim.engine import simulate
from fieldkit.sim.result import SimulationResult
from fieldkit.store.runstore import RunStore

PLANT = get_preset("paper")
ON = ("payload", "seal_friction", "pump_shortfall", "valve_deadband", "valve_latency")
SET_A = FieldVehiclePlan(
    on=ON, payload_kg=400.0, payload_sd_kg=300.0, seal_friction_n=400.0, pump_shortfall=0.75,
    valve_deadband=0.08, valve_latency_s=0.02,
)  # fmt: skip
SET_B = FieldVehiclePlan(
    on=ON, payload_kg=-600.0, payload_sd_kg=0.0, seal_friction_n=800.0, pump_shortfall=0.6,
    valve_deadband=0.12, valve_latency_s=0.045, pump_layout="axle",
)  # fmt: skip
"""The held-back set: other values, another pump layout, another seed."""
Identified = tuple[IdentifiedVehicle, dict[str, Any]]
"""What the campaign fixtures give: the identified vehicle and the campaign's truth."""


def _plan(
    fv: FieldVehiclePlan, controllers: tuple[str, ...], runs: int, duration_s: float = 16.0
) -> CampaignPlan:
    p = default_plan()
    return dataclasses.replace(
        p,
        runs=dataclasses.replace(
            p.runs, controllers=controllers, runs_per_controller=runs, duration_s=duration_s,
            lead_in_s=2.0, rest_s=10.0, return_s=10.0, controller_change_s=60.0,
        ),
        faults=(),
        field_vehicle=fv,
    )  # fmt: skip


def _campaign(root: Path, plan: CampaignPlan, seed: int) -> tuple[RunStore, dict[str, object]]:
    simulate_campaign(plan, root / "rec", seed, workers=1)
    store = RunStore(root / "store")
    ingest_directory(root / "rec", store, workers=1, progress=False)
    truth = json.loads((root / "rec" / "truth" / "field_vehicle.json").read_text())
    manifest = json.loads((root / "rec" / "manifest.json").read_text())
    truth["per_run_payload"] = {r["run_id"]: r["payload_kg"] for r in manifest["runs"]}
    return store, truth


@pytest.fixture(scope="session")
def set_a(tmp_path_factory: pytest.TempPathFactory) -> tuple[IdentifiedVehicle, dict[str, object]]:
    store, truth = _campaign(
        tmp_path_factory.mktemp("ident_a"), _plan(SET_A, ("passive", "afsa-bp-ts"), 1), 21
    )
    return identify_effects(store, PLANT, workers=1), truth


@pytest.fixture(scope="session")
def set_b(tmp_path_factory: pytest.TempPathFactory) -> tuple[IdentifiedVehicle, dict[str, object]]:
    # one 30 s run: on a single 16 s run the deadband comes out 27 % low (0.087 for 0.12),
    # on 30 s 20 % low; the fit's systematic part on this set (docs/field.md)
    store, truth = _campaign(
        tmp_path_factory.mktemp("ident_b"), _plan(SET_B, ("bp-ts",), 1, 30.0), 33
    )
    return identify_effects(store, PLANT, workers=1), truth


@pytest.fixture(scope="session")
def design(tmp_path_factory: pytest.TempPathFactory) -> tuple[RunStore, IdentifiedVehicle]:
    store, _ = _campaign(
        tmp_path_factory.mktemp("ident_0"),
        _plan(FieldVehiclePlan(), ("afsa-bp-ts",), 2), 45,
    )  # fmt: skip
    return store, identify_effects(store, PLANT, workers=1)


def _check_against_truth(iv: IdentifiedVehicle, truth: dict[str, object]) -> None:
    effects = truth["effects"]
    assert isinstance(effects, dict)
    for name in ON:
        est = iv.effects[name]
        true = float(effects[name]["value"])
        assert est.identifiable, est.reason
        ok = abs(est.value - true) <= 0.25 * abs(true) or abs(est.value - true) <= est.uncertainty
        assert ok, f"{name}: identified {est.value:.4g} +- {est.uncertainty:.2g}, truth {true:.4g}"


def test_identified_effects_match_the_truth(
    set_a: tuple[IdentifiedVehicle, dict[str, Any]],
) -> None:
    iv, truth = set_a
    _check_against_truth(iv, truth)
    # each run's payload against the manifest's, within 3 standard uncertainties
    per_run = truth["per_run_payload"]
    u = iv.per_run[0].payload_u_kg
    for run_id, value in iv.per_run_payload_kg.items():
        assert abs(value - per_run[run_id]) < 3.0 * u + 10.0, run_id
    table = iv.table()
    assert list(table.columns) == [
        "effect", "value", "unit", "uncertainty", "identifiable", "reason", "n_runs",
    ]  # fmt: skip
    assert list(table["effect"]) == list(EFFECT_NAMES)
    fe = iv.field_effects(["payload", "valve_latency"])
    assert fe.payload_kg == pytest.approx(iv.effects["payload"].value)
    assert fe.valve_latency_s == pytest.approx(iv.effects["valve_latency"].value)
    assert fe.seal_friction_n == 0.0
    assert fe.valve_deadband == 0.0


def test_held_back_values_and_layout(set_b: Identified) -> None:
    iv, truth = set_b
    _check_against_truth(iv, truth)
    assert all(r.valve is not None and r.valve.pump_layout == "axle" for r in iv.per_run)
    assert iv.pump_layout == "axle"
    assert iv.field_effects(["pump_shortfall"]).pump_layout == "axle"


def test_design_vehicle_shows_no_effect(design: tuple[RunStore, IdentifiedVehicle]) -> None:
    _, iv = design
    for name in ("payload", "seal_friction", "pump_shortfall", "valve_deadband", "valve_latency"):
        est = iv.effects[name]
        assert est.identifiable, est.reason
        assert abs(est.value) <= 2.0 * est.uncertainty + 1e-12, (name, est.value, est.uncertainty)
        assert not est.significant
    fe = iv.field_effects(list(EFFECT_NAMES))
    assert fe == FieldEffects(pump_layout=fe.pump_layout)


def test_missing_channels_make_effects_unidentifiable(
    design: tuple[RunStore, IdentifiedVehicle],
) -> None:
    store, _ = design
    runs = [store.get(m.run_id) for m in store.runs()]
    no_cmd = []
    for run in runs:
        drop = [f"valve_cmd_{c}" for c in CORNERS]
        no_cmd.append(dataclasses.replace(run, data=run.data.drop(columns=drop)))
    iv = ident.combine([identify_run(r, PLANT) for r in no_cmd])
    for name in ("valve_deadband", "valve_latency", "pump_shortfall"):
        est = iv.effects[name]
        assert not est.identifiable
        assert math.isnan(est.value)
        assert "valve_cmd_*" in est.reason, est.reason
        assert "2 of 2 active runs" in est.reason, est.reason
    assert iv.effects["payload"].identifiable
    no_p = [
        dataclasses.replace(r, data=r.data.drop(columns=[f"pressure_{c}" for c in CORNERS]))
        for r in runs
    ]
    iv = ident.combine([identify_run(r, PLANT) for r in no_p])
    for name in ("payload", "seal_friction", "valve_deadband", "valve_latency", "pump_shortfall"):
        est = iv.effects[name]
        assert not est.identifiable
        assert "pressure_*" in est.reason, (name, est.reason)
    passive = [
        dataclasses.replace(r, data=r.data.assign(**{f"valve_cmd_{c}": 0.0 for c in CORNERS}))
        for r in runs
    ]
    est = ident.combine([identify_run(r, PLANT) for r in passive]).effects["valve_latency"]
    assert not est.identifiable
    assert "no active run" in est.reason


def test_unusable_runs_are_skipped_and_counted(design: tuple[RunStore, IdentifiedVehicle]) -> None:
    store, _ = design
    ids = [m.run_id for m in store.runs()]
    iv = ident.combine([identify_run(store.get(ids[0]), PLANT)], skipped=[ids[1]])
    assert iv.skipped == (ids[1],)
    assert "1 unusable runs skipped" in iv.effects["payload"].reason
    assert not ident.combine([], skipped=ids).effects["payload"].identifiable


# --- the pieces against closed forms and the engine ---------------------------------------
def test_gas_law_inversion_is_the_forward_law_inverted() -> None:
    sp = pack_strut(PLANT.hps)
    x = np.linspace(-0.08, 0.08, 41)
    f = np.array([gas_force_dynamic(v, sp) for v in x])
    np.testing.assert_allclose(ident.gas_compression_from_force(f, sp), x, atol=1e-12)


def test_orifice_compression_recovers_a_known_motion() -> None:
    sp = pack_strut(PLANT.hps)
    fs = 200.0
    t = np.arange(2000) / fs
    x = 0.03 * np.sin(2 * np.pi * 1.3 * t) + 0.01 * np.sin(2 * np.pi * 2.1 * t + 0.5)
    xd = (
        2
        * np.pi
        * (0.039 * np.cos(2 * np.pi * 1.3 * t) + 0.021 * np.cos(2 * np.pi * 2.1 * t + 0.5))
    )
    c2 = np.where(xd >= 0, sp[3], sp[4])  # SP_C2_COMP, SP_C2_EXT
    force = np.array([gas_force_dynamic(v, sp) for v in x]) + c2 * xd * np.abs(xd)
    out = ident._orifice_compression(
        np.column_stack([force] * 4), np.full(4, xd[0]), 1 / fs, tuple(sp.tolist())
    )
    np.testing.assert_allclose(out[:, 0], x, atol=3e-4)  # the midpoint rule's error at 200 Hz


def test_chain_delays_the_command_by_the_latency() -> None:
    fs = 200.0
    t = np.arange(2000) / fs
    s_cmd = np.column_stack([0.5 * np.sin(2 * np.pi * 0.7 * t + k) for k in range(4)])
    zeros = np.zeros_like(s_cmd)
    rate = ident.valve_chain_rate(
        s_cmd, fs, PLANT, latency_s=0.0125, deadband=0.0, pump_shortfall=0.0, x_tot_m=zeros,
        v_l_mps=zeros, f_static_n=np.array(PLANT.sprayer.static_strut_load_n), spool_lag=False,
    )  # fmt: skip
    # the compensated valve: Q = s Q_max, a pure delay of 2.5 samples
    v_max = PLANT.actuator.max_velocity_mps
    shifted = np.column_stack([0.5 * np.sin(2 * np.pi * 0.7 * (t - 0.0125) + k) for k in range(4)])
    np.testing.assert_allclose(rate[10:], v_max * shifted[10:], atol=2e-4 * v_max)


def test_sensor_response() -> None:
    from fieldkit.sensors.sensorset import sensor_set

    p = sensor_set("table5").pressure  # 1st order at 200 Hz: |H| = 1/sqrt(2) at the edge
    h = ident.sensor_response(p, np.array([0.0, 200.0]))
    assert abs(h[0]) == pytest.approx(1.0)
    assert abs(h[1]) == pytest.approx(1 / math.sqrt(2))


def test_payload_from_static_pressures() -> None:
    loaded = with_payload(PLANT, 650.0)
    p = np.array(loaded.sprayer.static_strut_load_n) / PLANT.hps.area_rodless_m2
    assert ident.payload_from_pressures(p.tolist(), PLANT) == pytest.approx(650.0, rel=1e-9)


@pytest.fixture(scope="module")
def engine_run() -> tuple[PlantParams, SimulationResult]:
    fe = FieldEffects(
        valve_deadband=0.08, valve_latency_s=0.03, pump_shortfall=0.7, pump_layout="side"
    )
    truth = PLANT.with_(field_effects=fe)
    inputs = make_wheel_inputs("class-d", 15.0 / 3.6, 12.0, seed=3)
    return truth, simulate(truth, inputs, get_controller("bp-ts", plant=PLANT))


def test_valve_chain_is_the_engines(engine_run: tuple[PlantParams, SimulationResult]) -> None:
    truth, res = engine_run
    fe = truth.field_effects
    assert res.valve_command is not None
    x_l = -res.deflection_m
    hold = 0.5 / get_controller("bp-ts", plant=PLANT).rate_hz  # the command held a tick
    rate = ident.valve_chain_rate(
        res.valve_command, 1000.0, truth, latency_s=fe.valve_latency_s + hold,
        deadband=fe.valve_deadband, pump_shortfall=fe.pump_shortfall,
        x_tot_m=res.active_disp_m + x_l, v_l_mps=-res.deflection_rate_mps,
        f_static_n=res.static_strut_load_n, pump_layout="side",
    )  # fmt: skip
    engine = res.flow_m3ps / truth.hps.area_rodless_m2
    err = np.sqrt(np.mean((rate - engine)[2000:] ** 2))
    assert err < 0.01 * np.sqrt(np.mean(engine[2000:] ** 2))


def test_valve_fit_recovers_the_engines_chain(
    engine_run: tuple[PlantParams, SimulationResult],
) -> None:
    truth, res = engine_run
    assert res.valve_command is not None
    from fieldkit.sensors.sensorset import sensor_set

    s = sensor_set("table5")
    ideal = dataclasses.replace(
        s,
        pressure=dataclasses.replace(s.pressure, bandwidth_hz=None),
        displacement=dataclasses.replace(s.displacement, bandwidth_hz=None),
    )
    x_l = -res.deflection_m
    fit = ident.fit_valve_chain(
        res.valve_command, 1000.0, truth, res.active_disp_m, res.active_disp_m + x_l,
        -res.deflection_rate_mps, res.static_strut_load_n, IdentifySettings(edge_s=2.0),
        sensors=ideal, hold_s=0.001,
    )  # fmt: skip
    assert fit.pump_layout == "side"
    assert fit.latency_s == pytest.approx(0.03, abs=0.002)
    assert fit.pump_shortfall == pytest.approx(0.7, abs=0.05)
    assert fit.deadband == pytest.approx(0.08, abs=0.04)
