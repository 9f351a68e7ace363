"""Plant parameters: presets, derived quantities against independent computations, errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fieldkit.core.errors import ParameterError
from fieldkit.plant.params import (
    G_MPS2,
    PRESETS,
    ActuatorParams,
    HpsParams,
    SprayerParams,
    get_preset,
)
from fieldkit.plant.strut import strut_force


def test_bad_preset_name_lists_valid_names() -> None:
    with pytest.raises(ParameterError, match=r"unknown plant preset 'nope'.*ordinary, paper"):
        get_preset("nope")


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_are_named_and_valid(name: str) -> None:
    p = get_preset(name)
    assert p.name == name
    assert p.description


def test_stiffness_is_the_slope_of_eq1() -> None:
    # independent reference: central difference of the nonlinear Eq. (1) force at xL = 0
    h = get_preset("paper").hps
    dx = 1e-6
    f = strut_force(h, np.array([-dx, dx]), np.zeros(2))
    slope = (f[1] - f[0]) / (2 * dx)
    # truncation error of the central difference ~ F''' dx^2 / 6, far below 1e-6 relative
    assert h.stiffness_npm == pytest.approx(slope, rel=1e-6)
    # the notes' figure for Table 1, corrected areas: 84.9 kN/m
    assert h.stiffness_npm == pytest.approx(84.9e3, rel=1e-3)


def test_orifice_coefficient_is_bernoulli() -> None:
    # force = A2 * dp, dp = rho/2 * (Q/(Cd*A))^2, Q = A2 * v  (Eq. 1, valve term)
    h = HpsParams()
    v = 0.3
    q = h.area_rod_m2 * v
    dp = h.oil_density_kgpm3 / 2.0 * (q / (h.flow_coefficient * h.orifice_area_m2)) ** 2
    assert h.c2_orifice_Ns2pm2 * v * v == pytest.approx(h.area_rod_m2 * dp, rel=1e-12)
    # the accumulator port term is below 1 % of the damping (docs/plant.md)
    assert h.c2_accumulator_Ns2pm2 < 0.01 * h.c2_comp_Ns2pm2


def test_equivalent_linear_damper_is_least_squares_fit() -> None:
    # independent reference: least-squares slope of c2 v|v| over Gaussian samples
    h = HpsParams()
    sigma = 0.15
    v = np.random.default_rng(7).normal(0.0, sigma, 400_000)
    fc = h.c2_comp_Ns2pm2 * v * np.abs(v)
    slope = float(np.sum(fc * v) / np.sum(v * v))
    # Monte-Carlo error of E|v|^3 with 4e5 samples ~ 0.3 %; 1.5 % is 5 sigma
    assert h.linear_damping_Nspm(sigma) == pytest.approx(slope, rel=0.015)


def test_static_loads_balance_the_weight() -> None:
    s = replace(SprayerParams(), front_axle_m=2.0, rear_axle_m=2.6)
    loads = np.array(s.static_strut_load_n)
    assert loads.sum() == pytest.approx(s.body_mass_kg * G_MPS2, rel=1e-12)
    # moment balance about the CoM: front loads * a = rear loads * b
    assert loads[:2].sum() * s.front_axle_m == pytest.approx(loads[2:].sum() * s.rear_axle_m)
    tyre = np.array(s.static_tyre_load_n)
    assert np.allclose(tyre - loads, s.unsprung_mass_kg * G_MPS2)


def test_actuator_limits_follow_table5() -> None:
    a = ActuatorParams()
    assert a.max_force_n == pytest.approx(a.supply_pressure_pa * a.force_area_m2)
    assert a.max_velocity_mps == pytest.approx((60e-3 / 60.0) / 6.358e-3)
    with pytest.raises(ParameterError, match="exceeds the valve rating"):
        ActuatorParams(supply_pressure_pa=30e6)


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: HpsParams(area_rod_m2=7e-3), "must be smaller than"),
        (lambda: HpsParams(gas_pressure_pa=-1.0), r"gas_pressure_pa = -1.0"),
        (lambda: HpsParams(zeta=(0.0, -1.0, 0.0, 0.0)), "zeta"),
        (lambda: SprayerParams(pitch_inertia_kgm2=math.nan), "pitch_inertia_kgm2"),
        (lambda: SprayerParams(tyre_damping_Nspm=-1.0), "tyre_damping"),
    ],
)
def test_invalid_parameters_are_rejected(factory: object, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        factory()  # type: ignore[operator]


def test_zeta_terms_add_damping_in_the_right_direction() -> None:
    base = HpsParams()
    z = HpsParams(zeta=(0.0, 1.0, 0.0, 0.0))  # zeta_2: compression only
    assert z.c2_comp_Ns2pm2 > base.c2_comp_Ns2pm2
    assert z.c2_ext_Ns2pm2 == base.c2_ext_Ns2pm2
