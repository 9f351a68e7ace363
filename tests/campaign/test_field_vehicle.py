"""The campaign's field vehicle: the [field_vehicle] table, each run's plant and the truth
file the gap analysis is checked against."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from fieldkit.campaign.plan import FieldVehiclePlan, default_plan, load_plan, plan_to_toml
from fieldkit.campaign.runs import field_vehicle, plan_runs, run_payload_kg
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.core.errors import ParameterError
from fieldkit.plant.field import EFFECT_NAMES
from fieldkit.plant.params import get_preset

ON = FieldVehiclePlan(
    on=("payload", "seal_friction", "pump_shortfall", "valve_deadband", "valve_latency"),
    payload_kg=500.0,
    payload_sd_kg=200.0,
    seal_friction_n=300.0,
    pump_shortfall=0.6,
    valve_deadband=0.05,
    valve_latency_s=0.02,
)


def _plan(fv: FieldVehiclePlan = ON):  # type: ignore[no-untyped-def]
    p = default_plan()
    runs = dataclasses.replace(
        p.runs, controllers=("passive", "afsa-bp-ts"), runs_per_controller=2, duration_s=4.0,
        lead_in_s=2.0, rest_s=10.0, return_s=10.0, controller_change_s=60.0,
    )  # fmt: skip
    return dataclasses.replace(p, runs=runs, faults=(), field_vehicle=fv)


def test_plan_round_trips_and_rejects_bad_effects(tmp_path: Path) -> None:
    plan = _plan()
    path = tmp_path / "campaign.toml"
    path.write_text(plan_to_toml(plan))
    assert load_plan(path).field_vehicle == ON
    text = plan_to_toml(plan)
    for bad, match in (
        ('on = ["payload", "boom_roll"]', "boom_roll"),
        ("valve_latency_s = 0.9", "valve_latency_s"),
        ("pump_shortfall = -0.1", "pump_shortfall"),
    ):
        key = bad.split(" = ")[0]
        lines = [bad if ln.startswith(f"{key} = ") else ln for ln in text.splitlines()]
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(ParameterError, match=match):
            load_plan(path)
    path.write_text(text.replace("[field_vehicle]", "[field_vehicle]\nboom_mode_hz = 0.5"))
    with pytest.raises(ParameterError, match="boom_mode_hz"):
        load_plan(path)


def test_each_run_gets_the_effects_and_its_own_payload() -> None:
    plan = _plan()
    design = get_preset("paper")
    specs = plan_runs(plan)
    payloads = [run_payload_kg(plan, s) for s in specs]
    assert len(set(payloads)) == len(payloads)  # drawn per run
    assert payloads == [run_payload_kg(plan, s) for s in plan_runs(plan)]  # reproducibly
    vehicle = field_vehicle(design, plan, specs[0])
    fe = vehicle.field_effects
    assert (fe.seal_friction_n, fe.pump_shortfall, fe.valve_deadband, fe.valve_latency_s) == (
        300.0, 0.6, 0.05, 0.02,
    )  # fmt: skip
    assert vehicle.sprayer.body_mass_kg == pytest.approx(design.sprayer.body_mass_kg + payloads[0])
    # switched off: the magnitude stays in the plan, the vehicle is the design model
    off = _plan(dataclasses.replace(ON, on=()))
    assert field_vehicle(design, off, plan_runs(off)[0]) is design


def test_truth_file_states_the_field_vehicle(tmp_path: Path) -> None:
    plan = dataclasses.replace(
        _plan(), runs=dataclasses.replace(_plan().runs, runs_per_controller=1)
    )
    out = simulate_campaign(plan, tmp_path / "c", 3, workers=1).out_dir
    truth = json.loads((out / "truth" / "field_vehicle.json").read_text())
    assert sorted(truth["effects"]) == sorted(EFFECT_NAMES)
    for name, e in truth["effects"].items():
        assert set(e) >= {"value", "unit", "range", "source"}
        lo, hi = e["range"]
        assert lo <= e["value"] <= hi
        assert e["on"] == (name in ON.on)
    latency = truth["effects"]["valve_latency"]
    assert latency["value"] == pytest.approx(0.02)
    assert latency["unit"] == "s"
    assert truth["effects"]["seal_viscous"]["value"] == 0.0  # not switched on
    manifest = json.loads((out / "manifest.json").read_text())
    per_run = [r["payload_kg"] for r in manifest["runs"]]
    assert truth["effects"]["payload"]["value"] == pytest.approx(np.mean(per_run), rel=1e-6)
