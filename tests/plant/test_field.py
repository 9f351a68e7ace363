"""The field effects (fieldkit.plant.field) against closed forms and second implementations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fieldkit.control.linear import Skyhook
from fieldkit.core.errors import ParameterError
from fieldkit.plant.field import (
    EFFECT_NAMES,
    EFFECTS,
    FRICTION_VELOCITY_MPS,
    TANK_LENGTH_M,
    TANK_WIDTH_M,
    FieldEffects,
    effect_info,
    seal_friction,
    spool_deadband,
    with_payload,
    without_valve_side,
)
from fieldkit.plant.linear import linearise
from fieldkit.plant.params import get_preset
from fieldkit.plant.road import make_wheel_inputs
from fieldkit.plant.strut import strut_force
from fieldkit.sim.engine import simulate

PAPER = get_preset("paper")
V20 = 20.0 / 3.6


@pytest.fixture(scope="module")
def road():  # type: ignore[no-untyped-def]
    return make_wheel_inputs("class-d", V20, 3.0, seed=4, convention="paper")


def _sky() -> Skyhook:
    return Skyhook(PAPER, c_sky_nspm=2e6, c_pitch_nmsprad=5e6, c_roll_nmsprad=5e6)


def _run(road, **effects: float | str):  # type: ignore[no-untyped-def]
    plant = PAPER.with_(field_effects=FieldEffects(**effects))  # type: ignore[arg-type]
    return simulate(plant, road, _sky(), actuator="valve")


def test_deadband_closed_form() -> None:
    d = 0.2
    assert spool_deadband(0.1, d) == 0.0
    assert spool_deadband(-0.2, d) == 0.0
    assert spool_deadband(0.6, d) == pytest.approx((0.6 - d) / (1.0 - d), abs=1e-15)
    assert spool_deadband(-1.0, d) == pytest.approx(-1.0, abs=1e-15)  # full opening stays full
    assert spool_deadband(0.37, 0.0) == 0.37


def test_friction_closed_form() -> None:
    v = np.linspace(-0.3, 0.3, 13)
    f = np.array([seal_friction(x, 400.0, 900.0, FRICTION_VELOCITY_MPS) for x in v])
    np.testing.assert_allclose(f, 400.0 * np.tanh(v / FRICTION_VELOCITY_MPS) + 900.0 * v)
    assert seal_friction(0.2, 0.0, 0.0, FRICTION_VELOCITY_MPS) == 0.0


def test_all_zero_effects_are_the_design_model(road) -> None:  # type: ignore[no-untyped-def]
    a = simulate(PAPER, road, _sky(), actuator="valve")
    b = _run(road)
    assert FieldEffects().is_design
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.valve_opening, b.valve_opening)
    assert not np.any(b.friction_force_n)


def test_valve_side_effects_leave_a_passive_run_alone(road) -> None:  # type: ignore[no-untyped-def]
    """The valves of a passive run stay closed, so the pump, the deadband and the latency
    change none of its bits (the gap analysis replays its passive runs without them)."""
    fe = FieldEffects(
        payload_kg=250.0, seal_friction_n=300.0, pump_shortfall=0.8, pump_layout="axle",
        valve_deadband=0.2, valve_latency_s=0.013,
    )  # fmt: skip
    a = simulate(PAPER.with_(field_effects=fe), road, None, actuator="valve")
    stripped = without_valve_side(fe)
    assert (stripped.payload_kg, stripped.seal_friction_n) == (250.0, 300.0)
    assert stripped.pump_shortfall == stripped.valve_deadband == stripped.valve_latency_s == 0.0
    b = simulate(PAPER.with_(field_effects=stripped), road, None, actuator="valve")
    assert np.array_equal(a.x, b.x)
    assert np.array_equal(a.acc, b.acc)


def test_engine_friction_is_the_closed_form_and_not_in_the_pressure(road) -> None:  # type: ignore[no-untyped-def]
    r = _run(road, seal_friction_n=500.0, seal_viscous_Nspm=800.0)
    v_comp = -r.deflection_rate_mps
    expected = 500.0 * np.tanh(v_comp / FRICTION_VELOCITY_MPS) + 800.0 * v_comp
    np.testing.assert_allclose(r.friction_force_n, expected, rtol=1e-12, atol=1e-9)
    # the chamber pressure holds Eq. (1) and the active force, never the seal friction
    eq1 = strut_force(PAPER.hps, -r.deflection_m, v_comp, end_stops=True)
    np.testing.assert_allclose(r.strut_force_dyn_n, eq1, rtol=1e-9, atol=1e-6)
    p = r.chamber_pressure_pa * PAPER.hps.area_rodless_m2 - r.static_strut_load_n
    np.testing.assert_allclose(p, eq1 + r.act_force_n, rtol=1e-9, atol=1e-6)


def test_latency_delays_the_logged_command_then_lags_it(road) -> None:  # type: ignore[no-untyped-def]
    # second implementation: the spool is the exact first-order lag of the command the
    # driver issued D steps earlier (D = latency * fs, a whole number here)
    latency = 0.025
    r = _run(road, valve_latency_s=latency)
    dt = 1.0 / r.metadata["fs_hz"]
    d = round(latency / dt)
    cmd = r.valve_command
    assert cmd is not None
    decay = math.exp(-dt / PAPER.actuator.spool_time_constant_s)
    s = np.zeros_like(cmd)
    for k in range(cmd.shape[0] - 1):
        tgt = cmd[k - d] if k >= d else np.zeros(4)
        s[k + 1] = tgt + (s[k] - tgt) * decay
    np.testing.assert_allclose(r.valve_opening, s, atol=1e-12)
    assert np.abs(cmd).max() > 0.1  # the controller did command the valves


def test_fractional_latency_lies_between_its_whole_steps(road) -> None:  # type: ignore[no-untyped-def]
    a = _run(road, valve_latency_s=0.010)
    b = _run(road, valve_latency_s=0.0105)
    c = _run(road, valve_latency_s=0.011)
    ea, eb, ec = (np.sqrt(np.mean(x.acc[:, 0] ** 2)) for x in (a, b, c))
    assert min(ea, ec) - 1e-9 <= eb <= max(ea, ec) + 1e-9 or abs(eb - 0.5 * (ea + ec)) < 0.02 * ea


def test_deadband_blocks_flow_inside_the_overlap(road) -> None:  # type: ignore[no-untyped-def]
    d = 0.15
    r = _run(road, valve_deadband=d)
    inside = np.abs(r.valve_opening) <= d
    assert inside.any()
    assert (~inside).any()
    assert np.all(r.flow_m3ps[inside] == 0.0)
    assert np.any(r.flow_m3ps[~inside] != 0.0)


@pytest.mark.parametrize(
    ("layout", "sections"),
    [("shared", [[0, 1, 2, 3]]), ("axle", [[0, 1], [2, 3]]), ("side", [[0, 2], [1, 3]])],
)
def test_pump_shortfall_caps_each_sections_lift_flow(road, layout, sections) -> None:  # type: ignore[no-untyped-def]
    q_max = PAPER.actuator.max_flow_m3ps
    sf = 0.6
    free = _run(road)
    r = _run(road, pump_shortfall=sf, pump_layout=layout)
    for corners in sections:
        cap = (1.0 - sf) * len(corners) * q_max
        lift = np.clip(r.flow_m3ps[:, corners], 0.0, None).sum(axis=1)
        assert lift.max() <= cap * (1.0 + 1e-12)
        assert lift.max() > 0.99 * cap  # the cap binds on this road
        assert np.clip(free.flow_m3ps[:, corners], 0.0, None).sum(axis=1).max() > 1.2 * cap
    # the drop valves drain to tank: the pump does not limit them
    assert np.clip(r.flow_m3ps, None, 0.0).min() < -0.5 * (1.0 - sf) * q_max


def test_payload_scales_mass_inertia_and_stiffness() -> None:
    m = 800.0
    p = with_payload(PAPER, m)
    s0, s1 = PAPER.sprayer, p.sprayer
    assert s1.body_mass_kg == s0.body_mass_kg + m
    assert s1.pitch_inertia_kgm2 == pytest.approx(s0.pitch_inertia_kgm2 + m * TANK_LENGTH_M**2 / 12)
    assert s1.roll_inertia_kgm2 == pytest.approx(s0.roll_inertia_kgm2 + m * TANK_WIDTH_M**2 / 12)
    ratio = s1.body_mass_kg / s0.body_mass_kg
    # levelled gas spring at the same gas energy: k = r F0^2 / (pa0 Va0) grows with ratio^2
    assert p.hps.stiffness_npm == pytest.approx(PAPER.hps.stiffness_npm * ratio**2, rel=1e-12)
    assert sum(s1.static_strut_load_n) == pytest.approx(s1.body_mass_kg * 9.81)
    # closed form: heave frequency on stiff tyres sqrt(4k/m)/(2 pi) grows with sqrt(ratio)
    stiff = p.with_(sprayer=dataclasses.replace(s1, tyre_stiffness_npm=1e12))
    f = linearise(stiff).undamped_frequencies()
    f_heave = math.sqrt(4 * p.hps.stiffness_npm / s1.body_mass_kg) / (2 * math.pi)
    assert np.min(np.abs(f - f_heave)) < 1e-5 * f_heave
    assert with_payload(PAPER, 0.0) is PAPER
    with pytest.raises(ParameterError, match="body mass"):
        with_payload(PAPER, -8000.0)


def test_effect_registry_and_ranges() -> None:
    assert tuple(e.name for e in EFFECTS) == EFFECT_NAMES
    for e in EFFECTS:
        lo, hi = e.range
        assert lo <= 0.0 < hi
        assert e.unit
        assert e.source
    with pytest.raises(ParameterError, match="field effect"):
        effect_info("boom_roll")
    with pytest.raises(ParameterError, match="valve_deadband"):
        FieldEffects(valve_deadband=0.9)
