"""The Eq. (1) strut: nonlinear against linear at small amplitude, energy, bump stop."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from fieldkit.plant.params import HpsParams, get_preset
from fieldkit.plant.strut import (
    gas_potential_dynamic,
    gas_pressure,
    pack_strut,
    strut_force,
    strut_force_linear,
)


@pytest.fixture(scope="module")
def hps() -> HpsParams:
    return get_preset("paper").hps


def test_linear_and_nonlinear_agree_at_small_amplitude(hps: HpsParams) -> None:
    x = np.linspace(-2e-3, 2e-3, 41)
    f_nl = strut_force(hps, x, np.zeros_like(x))
    f_lin = strut_force_linear(hps, x, np.zeros_like(x))
    # second-order term of Eq. (1): relative deviation (r+1)/2 * F0 * x / (pa0 Va0), which is
    # 0.7 % at 2 mm; the bound below is that closed form plus 10 % for the cubic term
    bound = 1.1 * (hps.polytropic_index + 1) / 2 * hps.charge_force_n * np.abs(x) / hps.gas_energy_j
    mask = x != 0
    rel = np.abs(f_nl[mask] - f_lin[mask]) / np.abs(f_lin[mask])
    assert np.all(rel <= bound[mask])
    assert rel.max() > 0.5 * bound.max()  # the nonlinearity is really there
    # and grows: at 50 mm the linear model is off by more than 10 %
    big = strut_force(hps, np.array([0.05]), np.zeros(1))[0]
    assert big / (hps.stiffness_npm * 0.05) > 1.10


def test_damper_is_quadratic_and_dissipative(hps: HpsParams) -> None:
    v = np.array([-0.4, -0.1, 0.1, 0.4])
    f = strut_force(hps, np.zeros(4), v)
    assert np.all(f * v > 0)  # compression velocity > 0 pushes the body up: resists motion
    assert f[3] / f[2] == pytest.approx(16.0)
    assert f[3] == pytest.approx(hps.c2_comp_Ns2pm2 * 0.16)


def test_gas_potential_is_the_integral_of_the_force(hps: HpsParams) -> None:
    sp = pack_strut(hps)
    for x in (-0.05, 0.02, 0.08):
        ref, _ = quad(lambda s: strut_force(hps, np.array([s]), np.zeros(1))[0], 0.0, x)
        assert gas_potential_dynamic(x, sp) == pytest.approx(ref, rel=1e-9)


def test_gas_pressure_is_boyle_polytropic(hps: HpsParams) -> None:
    # p V^r = const with V = Va0 - (ms g / pa0) xL ... Eq. (1) written as a pressure
    sp = pack_strut(hps)
    x = 0.03
    v_gas = hps.gas_volume_m3 - hps.charge_force_n * x / hps.gas_pressure_pa
    expected = hps.gas_pressure_pa * (hps.gas_volume_m3 / v_gas) ** hps.polytropic_index
    assert gas_pressure(x, sp) == pytest.approx(expected, rel=1e-12)


def test_bump_stop_holds_the_force(hps: HpsParams) -> None:
    x = np.array([hps.max_compression_m, hps.max_compression_m + 0.1])
    f = strut_force(hps, x, np.zeros(2))
    assert np.all(np.isfinite(f))
    assert f[0] == f[1]


def test_end_stops_closed_form_and_potential() -> None:
    from fieldkit.plant.strut import end_stop_force, end_stop_potential

    hps = get_preset("paper").hps
    sp = pack_strut(hps)
    t, k = hps.travel_m, hps.end_stop_stiffness_npm
    assert end_stop_force(0.0, sp) == 0.0
    assert end_stop_force(0.99 * t, sp) == 0.0
    assert end_stop_force(-0.99 * t, sp) == 0.0
    # compressed past the travel the stop pushes the body up, extended past it pulls down
    assert end_stop_force(t + 0.01, sp) == pytest.approx(k * 0.01, rel=1e-12)
    assert end_stop_force(-t - 0.01, sp) == pytest.approx(-k * 0.01, rel=1e-12)
    for x in (t + 0.02, -t - 0.03):
        ref, _ = quad(lambda s: end_stop_force(s, sp), 0.0, x, points=[t, -t])
        assert end_stop_potential(x, sp) == pytest.approx(ref, rel=1e-9)


def test_strut_force_with_end_stops_adds_the_stop_force(hps: HpsParams) -> None:
    x = np.array([0.0, hps.travel_m + 0.01, -hps.travel_m - 0.02])
    v = np.array([0.1, -0.2, 0.3])
    eq1 = strut_force(hps, x, v)
    total = strut_force(hps, x, v, end_stops=True)
    k = hps.end_stop_stiffness_npm
    np.testing.assert_allclose(total - eq1, [0.0, k * 0.01, -k * 0.02], rtol=1e-9, atol=1e-9)
