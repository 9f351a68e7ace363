"""The oil-charging valve (Fig. 1, Eq. 6, Table 5): flow limits, port flow, driver, lag."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from fieldkit.core.errors import ParameterError
from fieldkit.plant.actuator import (
    actuator_kind,
    driver_command_np,
    pack_actuator,
    port_flow,
    port_pressure,
    spool_step,
    valve_flow_np,
)
from fieldkit.plant.params import ActuatorParams, HpsParams, get_preset
from fieldkit.plant.strut import pack_strut, strut_force

PAPER = get_preset("paper")
ACT, HPS = PAPER.actuator, PAPER.hps
QMAX = ACT.max_flow_m3ps
PS, DPC = ACT.supply_pressure_pa, ACT.compensator_margin_pa


def test_unknown_names_are_listed() -> None:
    with pytest.raises(ParameterError, match=r"unknown actuator model 'servo'.*ideal, valve"):
        actuator_kind("servo")
    with pytest.raises(ParameterError, match=r"unknown injection side 'pump'.*cylinder"):
        ActuatorParams(injection_side="pump")
    with pytest.raises(ParameterError, match="compensator_margin_pa must be below"):
        ActuatorParams(compensator_margin_pa=20e6)


def test_compensated_flow_and_its_limits() -> None:
    s = np.array([0.3, 1.0, -0.5, -1.0])
    # load-independent while the compensator has its margin (Table 5: 60 L/min at 24 V)
    p_mid = np.array([2e6, 14.9e6, 1.1e6, 12e6])
    assert np.allclose(valve_flow_np(ACT, HPS, s, p_mid), s * QMAX, rtol=1e-15)
    # below the margin: orifice law on the drop the valve still has
    p_lo = np.array([PS - 0.25 * DPC, PS - 0.64 * DPC, 0.36 * DPC, 0.09 * DPC])
    g = np.sqrt(np.array([0.25, 0.64, 0.36, 0.09]))
    assert np.allclose(valve_flow_np(ACT, HPS, s, p_lo), s * QMAX * g, rtol=1e-12)
    # lift stops at the supply pressure, drop at tank; no reverse flow beyond
    assert np.all(valve_flow_np(ACT, HPS, np.array([1.0, 1.0]), np.array([PS, 30e6])) == 0.0)
    assert np.all(valve_flow_np(ACT, HPS, np.array([-1.0, -1.0]), np.array([0.0, -1e5])) == 0.0)
    # never above the rating, and continuous in pressure (no switching): on a 1 kPa grid
    # the largest step is the sqrt law's first one, sqrt(1 kPa/dp_c) of Q_max = 3 %
    p = np.linspace(-1e6, 30e6, 31001)
    for si in (1.0, 0.4, -0.4, -1.0):
        q = valve_flow_np(ACT, HPS, np.full_like(p, si), p)
        assert np.abs(q).max() <= abs(si) * QMAX * (1 + 1e-15)
        assert np.abs(np.diff(q)).max() <= 1.01 * abs(si) * QMAX * math.sqrt(1e3 / DPC)


def test_port_flow_solves_its_own_pressure() -> None:
    # near the supply pressure the oil passing the damper raises the very pressure that
    # limits it; independent root by brentq on q - Q(s, p(q))
    sp, ap = pack_strut(HPS), pack_actuator(ACT, HPS)
    f_static = PAPER.sprayer.static_strut_load_n[0]
    cases = ((1.0, 0.225, 0.0), (1.0, 0.222, 0.02), (-1.0, -0.1, -0.15), (-0.6, -0.15, -0.1))
    for s, x_tot, v_l in cases:
        q = port_flow(s, x_tot, v_l, f_static, sp, ap)

        def res(qq: float, s: float = s, x_tot: float = x_tot, v_l: float = v_l) -> float:
            p = port_pressure(qq, x_tot, v_l, f_static, sp, ap)
            return float(qq - valve_flow_np(ACT, HPS, np.array(s), np.array(p)))

        ref = brentq(res, min(0.0, s * QMAX), max(0.0, s * QMAX), xtol=1e-16, rtol=1e-14)
        assert 0.0 < abs(q) < 0.99 * abs(s) * QMAX  # a limit is active in these states
        assert q == pytest.approx(ref, rel=1e-10, abs=1e-15)
    # with the margin available the flow is s*Q_max exactly
    assert port_flow(0.4, 0.0, 0.1, f_static, sp, ap) == 0.4 * QMAX


def test_driver_zero_small_and_saturated_commands() -> None:
    k, tau, a1 = HPS.stiffness_npm, ACT.driver_time_constant_s, ACT.flow_area_m2
    # a zero command with nothing charged keeps the valve exactly closed
    for v in (-0.3, 0.0, 0.2):
        assert driver_command_np(ACT, HPS, 0.0, 0.01, v, 0.0) == 0.0
    # at rest: the proportional displacement loop on x_p* = f/k_lin
    f = 500.0
    s = driver_command_np(ACT, HPS, f, 0.0, 0.0, 0.002)
    f_gas = float(strut_force(HPS, np.array(0.002), np.array(0.0)))  # the charged 2 mm
    assert s == pytest.approx(a1 * (f - f_gas) / (k * tau * QMAX), rel=1e-12)
    assert s == pytest.approx(a1 * (f / k - 0.002) / (QMAX * tau), rel=0.01)  # ~ k_lin
    # moving: the linearised delivered force (gas + incremental damping of the new flow)
    # lies between the present force and the command, never beyond it
    c2 = 0.5 * (HPS.c2_comp_Ns2pm2 + HPS.c2_ext_Ns2pm2)
    rng = np.random.default_rng(1)
    for _ in range(200):
        f_cmd, v = rng.uniform(-2e3, 2e3), rng.uniform(-0.4, 0.4)
        s = driver_command_np(ACT, HPS, f_cmd, 0.0, v, 0.0)
        f_lin = 2.0 * c2 * abs(v) * s * QMAX / a1
        assert np.sign(f_lin) == np.sign(f_cmd) or f_lin == 0.0
        assert abs(f_lin) <= abs(f_cmd) * (1 + 1e-12)
    # a large command saturates at full opening (24 V) ...
    assert driver_command_np(ACT, HPS, 1e6, 0.0, 0.0, 0.0) == 1.0
    assert driver_command_np(ACT, HPS, -1e6, 0.0, 0.0, 0.0) == -1.0
    # ... and the stroke stops close the valve at the limits
    x_max = ACT.max_active_displacement_m
    assert driver_command_np(ACT, HPS, 1e6, 0.0, 0.0, x_max) == 0.0
    assert driver_command_np(ACT, HPS, 1e6, 0.0, 0.0, x_max - 0.005) == pytest.approx(0.5)
    assert driver_command_np(ACT, HPS, -1e6, 0.0, 0.0, -x_max) == 0.0
    assert driver_command_np(ACT, HPS, 1e6, HPS.max_compression_m, 0.0, 0.0) == 0.0
    # oil entering at the accumulator meets no damping: the pure displacement loop
    acc = replace(ACT, injection_side="accumulator")
    assert driver_command_np(acc, HPS, f, 0.0, 0.3, 0.0) == pytest.approx(
        driver_command_np(acc, HPS, f, 0.0, 0.0, 0.0)
    )


def test_port_pressure_is_the_strut_force_over_a1() -> None:
    sp, ap = pack_strut(HPS), pack_actuator(ACT, HPS)
    q, x_tot, v_l, f0 = 4e-4, 0.03, -0.05, 18e3
    v_tot = v_l + q / ACT.flow_area_m2
    total = f0 + float(strut_force(HPS, np.array(x_tot), np.array(v_tot)))
    assert port_pressure(q, x_tot, v_l, f0, sp, ap) == pytest.approx(total / HPS.area_rodless_m2)
    ap_acc = pack_actuator(replace(ACT, injection_side="accumulator"), HPS)
    gas_only = f0 + float(strut_force(HPS, np.array(x_tot), np.array(0.0)))
    assert port_pressure(q, x_tot, v_l, f0, sp, ap_acc) == pytest.approx(gas_only / 6.358e-3)


def test_spool_lag_is_first_order() -> None:
    # independent reference: ds/dt = (s_cmd - s)/tau integrated with solve_ivp
    ap = pack_actuator(ACT, HpsParams())
    tau = ACT.spool_time_constant_s
    sol = solve_ivp(lambda t, s: (0.8 - s) / tau, (0, 0.05), [0.1], rtol=1e-11, atol=1e-13)
    s = 0.1
    for _ in range(50):
        s = spool_step(s, 0.8, 1e-3, ap)
    assert s == pytest.approx(sol.y[0, -1], rel=1e-8)
