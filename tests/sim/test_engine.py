"""The compiled engine against independent references: rest, solve_ivp, energy, lift-off,
actuators, spectra, errors, and the result object."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal

from fieldkit.control.linear import Skyhook
from fieldkit.core.errors import AnalysisError, ParameterError, RoadError
from fieldkit.core.signals import N_Y
from fieldkit.plant.params import get_preset
from fieldkit.plant.road import (
    ObstacleSpec,
    WheelInputs,
    make_wheel_inputs,
    obstacle_inputs,
)
from fieldkit.plant.strut import (
    end_stop_force,
    end_stop_potential,
    gas_force_dynamic,
    gas_potential_dynamic,
    pack_strut,
)
from fieldkit.sim.engine import simulate
from fieldkit.sim.reference import simulate_reference

PAPER = get_preset("paper")
V20 = 20.0 / 3.6


def _flat(n: int = 2001, fs: float = 1000.0) -> WheelInputs:
    return WheelInputs(
        t_s=np.arange(n) / fs,
        q_m=np.zeros((n, 4)),
        qdot_mps=np.zeros((n, 4)),
        speed_mps=np.full(n, 5.0),
        road="flat",
        fs_hz=fs,
    )


def test_no_road_no_motion() -> None:
    for actuator in ("valve", "ideal"):
        r = simulate(PAPER, _flat(), actuator=actuator)
        assert np.all(r.x == 0.0)
        assert np.all(r.acc == 0.0)
        assert np.all(r.tyre_force_dyn_n == 0.0)


def test_engine_agrees_with_solve_ivp_reference() -> None:
    # Same equations written twice (compiled RK4 at 1 kHz vs plain-Python RHS under an
    # adaptive RK45 at rtol 1e-5). Their difference is integration error, ~0.1 % RMS
    # (measured); 1 % leaves room for platforms yet fails for any modelling difference
    # (a 2 % change in one inertia or in the orifice area moves the signals by > 1 %).
    w = make_wheel_inputs("class-d", V20, 2.0, seed=11, convention="paper")
    r = simulate(PAPER, w)
    ref = simulate_reference(PAPER, w, rtol=1e-5, atol=1e-8)
    for j in range(3):
        err = np.sqrt(np.mean((r.acc[:, j] - ref.acc[:, j]) ** 2))
        assert err < 0.01 * np.sqrt(np.mean(ref.acc[:, j] ** 2))
    assert np.max(np.abs(r.x - ref.x)) < 0.01 * np.max(np.abs(ref.x))


def _energy(r, plant) -> np.ndarray:  # type: ignore[no-untyped-def]
    s = plant.sprayer
    x = r.x
    ke = 0.5 * (
        s.body_mass_kg * x[:, 7] ** 2
        + s.pitch_inertia_kgm2 * x[:, 8] ** 2
        + s.roll_inertia_kgm2 * x[:, 9] ** 2
        + s.unsprung_mass_kg * np.sum(x[:, 10:14] ** 2, axis=1)
    )
    sp = pack_strut(plant.hps)
    strut = np.array(
        [
            [gas_potential_dynamic(-d, sp) + end_stop_potential(-d, sp) for d in row]
            for row in r.deflection_m
        ]
    )
    tyre = 0.5 * s.tyre_stiffness_npm * np.sum((x[:, 3:7] - r.q_m) ** 2, axis=1)
    return np.asarray(ke + strut.sum(axis=1) + tyre)


def _multisine_road(duration_s: float, seed: int, fs: float = 1000.0) -> WheelInputs:
    """Smooth random-phase multi-sine under each wheel, 0.5-12 Hz, a few mm per tone."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * fs)) / fs
    f = np.linspace(0.5, 12.0, 24)
    amp = 0.004 / (1.0 + f / 3.0)
    phase = rng.uniform(0.0, 2 * np.pi, (24, 4))
    q = np.sin(2 * np.pi * f[:, None, None] * t[None, :, None] + phase[:, None, :])
    q = np.einsum("f,ftc->tc", amp, q)
    qd = np.einsum(
        "f,ftc->tc",
        amp * 2 * np.pi * f,
        np.cos(2 * np.pi * f[:, None, None] * t[None, :, None] + phase[:, None, :]),
    )
    return WheelInputs(t, q, qd, np.full(t.size, 5.0), f"multisine seed={seed}", fs)


@pytest.mark.parametrize("travel_m", [None, 0.002])
def test_energy_balance_of_the_passive_system(travel_m: float | None) -> None:
    # Input work of the road through the tyres = change of stored energy (kinetic, Eq. 1 gas
    # spring, end stops, tyre springs) + dissipation (tyre damping and Eq. (1) flow losses),
    # each from the logged histories with the trapezoid rule. The road is smooth (multi-sine)
    # so the quadrature error is O(dt^2) ~ 1e-5 relative; 1 % fails for any missing or wrong
    # term. With a 2 mm travel every strut works in its end stops.
    plant = (
        PAPER
        if travel_m is None
        else PAPER.with_(hps=dataclasses.replace(PAPER.hps, travel_m=travel_m))
    )
    w = _multisine_road(10.0, seed=5)
    r = simulate(plant, w)
    tyre_total = r.tyre_force_dyn_n + r.static_tyre_load_n
    assert tyre_total.min() > 0.0  # no lift-off, so the tyre potential is 1/2 kt dz^2
    # The engine's road is piecewise linear: over step k its rate is the constant slope
    # qd[k], so the tyre power is integrated step by step with that slope at both ends
    # (right limit at t_k, left limit at t_k+1), tyre forces recomputed from the states.
    dt = 1.0 / w.fs_hz
    s = PAPER.sprayer
    zu, vu, q, qd = r.x[:, 3:7], r.x[:, 10:14], r.q_m, r.qdot_mps
    rel_a = vu[:-1] - qd[:-1]  # tyre deflection rate at t_k+
    rel_b = vu[1:] - qd[:-1]  # ... at t_k+1-
    t_a = -s.tyre_stiffness_npm * (zu[:-1] - q[:-1]) - s.tyre_damping_Nspm * rel_a
    t_b = -s.tyre_stiffness_npm * (zu[1:] - q[1:]) - s.tyre_damping_Nspm * rel_b
    w_in = float(np.sum(qd[:-1] * (t_a + t_b)) * dt / 2)
    tyre_diss = float(np.sum(s.tyre_damping_Nspm * (rel_a**2 + rel_b**2)) * dt / 2)
    sp = pack_strut(plant.hps)
    gas = np.vectorize(lambda d: gas_force_dynamic(-d, sp) + end_stop_force(-d, sp))(r.deflection_m)
    f_damp = r.strut_force_dyn_n - gas  # the Eq. (1) flow-loss force
    strut_diss = np.trapezoid(np.sum(f_damp * (-r.deflection_rate_mps), axis=1), r.t_s)
    w_diss = tyre_diss + strut_diss
    e = _energy(r, plant)
    if travel_m is not None:
        assert np.max(np.abs(r.deflection_m)) > 2.0 * travel_m  # the stops did work
    assert w_diss > 0.5 * w_in  # dissipation is a large term, not a rounding
    assert abs(w_in - (e[-1] - e[0] + w_diss)) < 0.01 * w_in


def test_tyre_lift_off() -> None:
    # a 0.25 m, 1 m long bump at 5 m/s throws the left wheels off the ground
    spec = ObstacleSpec(shape="cosine", height_m=0.25, length_m=1.0, ramp_m=0.0, side="left")
    w = obstacle_inputs(spec, 5.0, 4.0)
    r = simulate(PAPER, w)
    total = r.tyre_force_dyn_n + r.static_tyre_load_n
    assert total.min() == 0.0  # lifted off ...
    assert np.all(total >= 0.0)  # ... and never pulled
    off = total[:, 0] == 0.0
    assert off.sum() > 5
    # in the air the wheel obeys m_u zu'' = -(strut dynamic force) - static tyre load
    s = PAPER.sprayer
    expected = (-r.strut_force_dyn_n[off, 0] - r.static_tyre_load_n[0]) / s.unsprung_mass_kg
    assert np.allclose(r.acc[off, 3], expected, rtol=1e-12)
    # the reference solver implements lift-off on its own and agrees
    ref = simulate_reference(PAPER, w, rtol=1e-7, atol=1e-10)
    err = np.sqrt(np.mean((r.acc[:, 0] - ref.acc[:, 0]) ** 2))
    assert err < 0.02 * np.sqrt(np.mean(ref.acc[:, 0] ** 2))


def test_ideal_actuator_delivers_the_command() -> None:
    w = make_wheel_inputs("class-d", V20, 3.0, seed=2, convention="paper")
    sky = Skyhook(PAPER, c_sky_nspm=80e3)
    r = simulate(PAPER, w, sky, actuator="ideal")
    assert np.abs(r.act_cmd_n).max() > 1e3
    assert np.array_equal(r.act_force_n, r.act_cmd_n)


def test_valve_limits_are_respected() -> None:
    w = make_wheel_inputs("class-d", V20, 5.0, seed=2, convention="paper")
    sky = Skyhook(PAPER, c_sky_nspm=2e6, c_pitch_nmsprad=5e6, c_roll_nmsprad=5e6)
    r = simulate(PAPER, w, sky, actuator="valve")
    volts = r.valve_voltage_v
    assert np.abs(volts).max() > 23.9  # the command saturates (the lagged spool nears 24 V)
    assert np.all(np.abs(volts) <= 24.0)  # ... within 0-24 V on each valve
    q_max = 60e-3 / 60.0
    assert np.abs(r.flow_m3ps).max() > 0.99 * q_max  # the 60 L/min limit binds ...
    assert np.abs(r.flow_m3ps).max() <= q_max * (1 + 1e-12)  # ... and holds
    # Eq. (6): the active displacement is the integral of the flow over A1 (trapezoid on the
    # logged flow against the engine's RK4 over the lagged spool: they differ by the
    # in-step curvature of the 30 ms lag, ~1e-4 of each step; 0.1 mm over 5 s)
    xp = np.cumsum(np.vstack([np.zeros(4), (r.flow_m3ps[1:] + r.flow_m3ps[:-1]) / 2]), axis=0)
    assert np.allclose(xp * 1e-3 / PAPER.hps.area_rodless_m2, r.active_disp_m, atol=1e-4)
    assert np.abs(r.active_disp_m).max() <= PAPER.actuator.max_active_displacement_m + 0.005
    # the delivered force lags and falls short of the (huge) command
    assert np.abs(r.act_force_n - r.act_cmd_n).max() > 1e3
    effort = r.control_effort()
    assert (effort["max_flow_m3ps"] <= q_max * (1 + 1e-12)).all()
    assert (effort["mean_hydraulic_power_w"] > 0).all()
    assert np.allclose(
        r.hydraulic_power_w, PAPER.actuator.supply_pressure_pa * np.maximum(r.flow_m3ps, 0)
    )


def test_zero_command_is_exactly_passive() -> None:
    w = make_wheel_inputs("class-d", V20, 3.0, seed=3, convention="paper")
    passive = simulate(PAPER, w, actuator="ideal")
    for act in ("valve", "ideal"):
        zero = Skyhook(PAPER, c_sky_nspm=0.0, c_pitch_nmsprad=0.0, c_roll_nmsprad=0.0)
        r = simulate(PAPER, w, zero, actuator=act)
        assert np.array_equal(r.x, passive.x)  # bit for bit
        assert np.array_equal(r.acc, passive.acc)
        assert np.all(r.act_force_n == 0.0)
        assert np.all(r.flow_m3ps == 0.0)
        assert np.all(r.valve_voltage_v == 0.0)
        assert np.all(r.active_disp_m == 0.0)


def _held_spool_run(s_hold: float, t_open_s: float, t_end_s: float) -> tuple[np.ndarray, ...]:
    """The compiled right-hand side with the spool of all four valves held at ``s_hold``
    for ``t_open_s`` then closed, on a flat road, integrated by solve_ivp (the driver and the
    spool lag are bypassed: this checks the charged strut itself)."""
    from scipy.integrate import solve_ivp

    from fieldkit.plant.actuator import ACT_VALVE, pack_actuator
    from fieldkit.sim import engine

    bp, sp = engine.pack_body(PAPER), pack_strut(PAPER.hps)
    ap = pack_actuator(PAPER.actuator, PAPER.hps)
    fp = engine.pack_field(PAPER.field_effects, 1000.0, PAPER.actuator.max_flow_m3ps)
    z = np.zeros((2, 4))

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        out = np.zeros(engine.N_X)
        s = np.full(4, s_hold if t < t_open_s else 0.0)
        frc = np.zeros((engine.N_FRC, 4))
        engine._deriv(x, z, z, 0, 0.0, ACT_VALVE, np.zeros(4), s, bp, sp, ap, fp, out, frc)
        return out

    kw = {"rtol": 1e-9, "atol": 1e-12, "max_step": 2e-3}
    a = solve_ivp(rhs, (0.0, t_open_s), np.zeros(engine.N_X), **kw)
    b = solve_ivp(rhs, (t_open_s, t_end_s), a.y[:, -1], **kw)
    return a.y[:, -1], b.y[:, -1], b.t, b.y


def test_constant_lift_charges_volume_and_raises_the_body() -> None:
    # open the lift valves at s = 0.05 for 4 s on a flat road: the compensated valve
    # delivers s*Q_max (the chamber stays far below Ps - dp_c), so the injected volume is
    # s*Q_max*T; at rest again the gas force is back at the static load, F(xL + xp) = F(0)
    # for any gas law, so xL = -xp: each strut is longer by xp, the tyres carry the same
    # load, and the body rises by exactly xp (closed form). The charge is slow (8 mm/s) so
    # little ringing is left: the quadratic damper hardly damps small motions, and the
    # hardening gas spring shifts the mean of a ringing body down by its amplitude squared.
    s, t_open = 0.05, 4.0
    x_open, x_end, t, y = _held_spool_run(s, t_open, 6.0)
    vol = x_open[14:18] * PAPER.actuator.flow_area_m2
    assert np.allclose(vol, s * PAPER.actuator.max_flow_m3ps * t_open, rtol=1e-9)
    xp = x_end[14]
    late = t > 5.0
    heave = np.trapezoid(y[0, late], t[late]) / (t[-1] - t[late][0])  # mean over ~3 rings
    assert heave == pytest.approx(xp, rel=0.005)  # measured 0.03 %
    assert np.abs(y[1:3, late]).max() < 1e-6  # no pitch, no roll (equal static loads)
    assert np.abs(y[3:7, late]).max() < 2e-4  # wheels back on their static tyre load


def test_small_command_gives_a_small_force() -> None:
    # a skyhook scaled to ~100 N RMS command: the delivered force is of the same order
    w = make_wheel_inputs("class-d", V20, 5.0, seed=6, convention="paper")
    sky = Skyhook(PAPER, c_sky_nspm=1.8e3, c_pitch_nmsprad=9e3, c_roll_nmsprad=3e3)
    r = simulate(PAPER, w, sky, actuator="valve")
    cmd = float(np.sqrt(np.mean(r.act_cmd_n**2)))
    got = float(np.sqrt(np.mean(r.act_force_n**2)))
    assert 50.0 < cmd < 200.0
    assert got < 3.0 * cmd  # measured ratio ~1.2
    assert np.abs(r.act_force_n).max() < 1e3  # never kN


def test_energy_balance_with_the_pump() -> None:
    # Pump work (Ps*Q on lift) + road work = change of stored energy (kinetic, gas at the
    # total compression xL + xp, tyres, and the static load lifted by the charged oil,
    # S*xp) + dissipation (tyres, Eq. (1) losses at the total flow, and the valves:
    # (Ps - p1)*Q on lift, p1*|Q| on drop, p1 the chamber pressure the oil meets).
    # Trapezoid rule on smooth histories: O(dt^2); 1 % fails for any missing term (the
    # pump work and the valve losses are each > 10 % of the total).
    w = _multisine_road(6.0, seed=7)
    sky = Skyhook(PAPER, c_sky_nspm=20e3, c_pitch_nmsprad=100e3, c_roll_nmsprad=50e3)
    r = simulate(PAPER, w, sky)
    assert (r.tyre_force_dyn_n + r.static_tyre_load_n).min() > 0.0
    dt = 1.0 / w.fs_hz
    s = PAPER.sprayer
    sp = pack_strut(PAPER.hps)
    zu, vu, q, qd = r.x[:, 3:7], r.x[:, 10:14], r.q_m, r.qdot_mps
    rel_a, rel_b = vu[:-1] - qd[:-1], vu[1:] - qd[:-1]
    t_a = -s.tyre_stiffness_npm * (zu[:-1] - q[:-1]) - s.tyre_damping_Nspm * rel_a
    t_b = -s.tyre_stiffness_npm * (zu[1:] - q[1:]) - s.tyre_damping_Nspm * rel_b
    w_road = float(np.sum(qd[:-1] * (t_a + t_b)) * dt / 2)
    tyre_diss = float(np.sum(s.tyre_damping_Nspm * (rel_a**2 + rel_b**2)) * dt / 2)
    x_tot = -r.deflection_m + r.active_disp_m
    v_tot = -r.deflection_rate_mps + r.flow_m3ps / PAPER.actuator.flow_area_m2
    gas = np.vectorize(lambda x: gas_force_dynamic(x, sp))(x_tot)
    f_loss = r.strut_force_dyn_n + r.act_force_n - gas
    strut_diss = np.trapezoid(np.sum(f_loss * v_tot, axis=1), r.t_s)
    q_v, p1 = r.flow_m3ps, r.chamber_pressure_pa
    ps = PAPER.actuator.supply_pressure_pa
    pump = np.trapezoid(np.sum(ps * np.maximum(q_v, 0.0), axis=1), r.t_s)
    valve_loss = np.where(q_v > 0.0, (ps - p1) * q_v, -p1 * q_v)
    valve_diss = np.trapezoid(np.sum(valve_loss, axis=1), r.t_s)
    ke = 0.5 * (
        s.body_mass_kg * r.x[:, 7] ** 2
        + s.pitch_inertia_kgm2 * r.x[:, 8] ** 2
        + s.roll_inertia_kgm2 * r.x[:, 9] ** 2
        + s.unsprung_mass_kg * np.sum(r.x[:, 10:14] ** 2, axis=1)
    )
    gas_e = np.vectorize(lambda x: gas_potential_dynamic(x, sp))(x_tot).sum(axis=1)
    tyre_e = 0.5 * s.tyre_stiffness_npm * np.sum((zu - q) ** 2, axis=1)
    lift_e = np.sum(r.static_strut_load_n * r.active_disp_m, axis=1)
    e = ke + gas_e + tyre_e + lift_e
    total_in = pump + w_road
    assert pump > 0.1 * total_in
    assert valve_diss > 0.1 * total_in
    balance = e[-1] - e[0] + tyre_diss + strut_diss + valve_diss
    assert abs(total_in - balance) < 0.01 * total_in


def test_passive_body_psd_peaks_between_1_5_and_3_hz() -> None:
    w = make_wheel_inputs("class-d", V20, 50.0, seed=21, convention="paper")
    r = simulate(PAPER, w)
    f, pxx = signal.welch(r.acc[:, 0], fs=1000.0, nperseg=8192)
    band = f > 0.3
    f_peak = f[band][np.argmax(pxx[band])]
    assert 1.5 <= f_peak <= 3.0


def test_controller_rate_must_divide_fs() -> None:
    sky = Skyhook(PAPER, rate_hz=300.0)
    with pytest.raises(ParameterError, match=r"300 Hz.*does not divide.*1000 Hz"):
        simulate(PAPER, _flat(), sky)


def test_nan_inputs_are_rejected() -> None:
    q = np.zeros((100, 4))
    q[50, 2] = np.nan
    with pytest.raises(RoadError, match="NaN"):
        WheelInputs(np.arange(100) / 1e3, q, np.zeros((100, 4)), np.ones(100), "bad", 1e3)
    n_ticks = 2001
    noise = np.zeros((n_ticks, N_Y))
    noise[3, 0] = np.nan
    with pytest.raises(ParameterError, match="meas_noise holds NaN"):
        simulate(PAPER, _flat(), meas_noise=noise)
    with pytest.raises(ParameterError, match=r"meas_noise has shape \(5, 22\)"):
        simulate(PAPER, _flat(), meas_noise=np.zeros((5, N_Y)))


def test_bad_options_are_rejected() -> None:
    with pytest.raises(ParameterError, match="unknown actuator model 'x'"):
        simulate(PAPER, _flat(), actuator="x")
    with pytest.raises(ParameterError, match="longer than the road"):
        simulate(PAPER, _flat(), duration_s=10.0)


def test_measurement_noise_reaches_the_controller() -> None:
    w = make_wheel_inputs("class-d", V20, 2.0, seed=2, convention="paper")
    sky = Skyhook(PAPER)
    clean = simulate(PAPER, w, sky, actuator="ideal")
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 0.05, (w.n, N_Y))
    noisy = simulate(PAPER, w, sky, actuator="ideal", meas_noise=noise)
    again = simulate(PAPER, w, sky, actuator="ideal", meas_noise=noise)
    assert not np.array_equal(clean.act_cmd_n, noisy.act_cmd_n)
    assert np.array_equal(noisy.act_cmd_n, again.act_cmd_n)  # deterministic


def test_result_object() -> None:
    w = make_wheel_inputs("class-d", V20, 4.0, seed=4, convention="paper")
    r = simulate(PAPER, w, duration_s=3.0, seed=4)
    assert r.t_s[-1] == pytest.approx(3.0)
    frame = r.to_pandas()
    for col in (
        "t", "body_acc", "pitch_acc", "roll_acc", "z_b", "pitch", "roll", "defl_fl",
        "strut_force_rr", "tyre_force_fl", "act_force_fr", "valve_cmd_rl", "flow_rr",
        "q_fl", "zu_rr", "alpha1", "alpha2", "beta",
    ):  # fmt: skip
        assert col in frame.columns
    a = frame["body_acc"].to_numpy()
    assert r.rms("body_acc") == pytest.approx(np.sqrt(np.mean(a**2)))
    assert r.ptp("pitch_acc", 1.0, 2.0) == pytest.approx(
        np.ptp(frame["pitch_acc"][(frame.t >= 1.0) & (frame.t <= 2.0)])
    )
    # strut force total = static share + dynamic; mean stays near the static share (within
    # what the road's slow height wander does to the gas spring over 3 s: here the struts
    # end 12 mm extended on average, 5.4 % below the static force)
    assert frame["strut_force_fl"].mean() == pytest.approx(r.static_strut_load_n[0], rel=0.08)
    assert list(r.summary().index) == ["body_acc", "pitch_acc", "roll_acc"]
    assert r.metadata["plant"] == "paper"
    assert r.metadata["seed"] == 4
    assert "body_acc" in str(r)
    fig = r.plot()
    assert len(fig.axes) == 3
    with pytest.raises(AnalysisError, match="no column 'nope'"):
        r.rms("nope")
    with pytest.raises(AnalysisError, match="no samples"):
        r.rms("body_acc", 10.0, 11.0)


def test_end_stops_engine_agrees_with_reference_and_limits_the_stroke() -> None:
    # a travel of 2 mm so that the multi-sine road drives every strut into its stops; the
    # two implementations must still agree, and the stroke is smaller than without stops
    hps = dataclasses.replace(PAPER.hps, travel_m=0.002)
    plant = PAPER.with_(hps=hps)
    w = _multisine_road(2.0, seed=7)
    r = simulate(plant, w)
    assert np.max(np.abs(r.deflection_m)) > 0.004  # well into the stops
    ref = simulate_reference(plant, w, rtol=1e-6, atol=1e-9)
    for j in range(3):
        err = np.sqrt(np.mean((r.acc[:, j] - ref.acc[:, j]) ** 2))
        assert err < 0.01 * np.sqrt(np.mean(ref.acc[:, j] ** 2))
    free = simulate(PAPER, w)
    assert np.max(np.abs(r.deflection_m)) < np.max(np.abs(free.deflection_m))
