"""The linearised 7-DOF model against its eigenvalues, closed forms and the engine's RHS."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import expm

from fieldkit.core.errors import ParameterError
from fieldkit.plant.actuator import ACT_IDEAL, pack_actuator
from fieldkit.plant.linear import STATE_NAMES, linearise
from fieldkit.plant.params import get_preset
from fieldkit.plant.strut import pack_strut
from fieldkit.sim import engine


@pytest.fixture(scope="module")
def model():  # type: ignore[no-untyped-def]
    return linearise(get_preset("paper"))


def test_natural_frequencies_are_the_eigenvalues_of_a(model) -> None:  # type: ignore[no-untyped-def]
    lam = np.linalg.eigvals(model.A)
    pairs = lam[lam.imag > 1e-9]
    expected = np.sort(np.abs(pairs)) / (2 * np.pi)
    assert np.allclose(model.natural_frequencies(), expected, rtol=1e-10)
    assert len(model.modes()) + len(pairs) == 14


def test_heave_closed_form_two_dof(model) -> None:  # type: ignore[no-untyped-def]
    # undamped heave: body m on 4 struts k, all four wheels (4 mu) on 4 tyres kt; symmetric
    # a = b so heave decouples exactly. Closed form: roots of the 2-DOF characteristic.
    p = get_preset("paper")
    m, mu = p.sprayer.body_mass_kg, 4 * p.sprayer.unsprung_mass_kg
    k, kt = 4 * p.hps.stiffness_npm, 4 * p.sprayer.tyre_stiffness_npm
    # det([[k - m w2, -k], [-k, k + kt - mu w2]]) = 0
    coeff = [m * mu, -(m * (k + kt) + mu * k), k * kt]
    w2 = np.roots(coeff).real
    f_closed = np.sqrt(w2) / (2 * np.pi)
    f_model = model.undamped_frequencies()
    for f in f_closed:
        assert np.min(np.abs(f_model - f)) < 1e-9 * f


def test_quarter_car_single_mass_limit() -> None:
    # stiff tyres: the body heave tends to sqrt(4k/m)/(2 pi)
    p = get_preset("paper")
    stiff = replace(p, sprayer=replace(p.sprayer, tyre_stiffness_npm=1e12))
    f = linearise(stiff).undamped_frequencies()
    f_heave = np.sqrt(4 * p.hps.stiffness_npm / p.sprayer.body_mass_kg) / (2 * np.pi)
    assert np.min(np.abs(f - f_heave)) < 1e-5 * f_heave


def _nonlinear_rhs(x: np.ndarray, q: np.ndarray, qd: np.ndarray, f: np.ndarray) -> np.ndarray:
    p = get_preset("paper")
    out = np.zeros(engine.N_X)
    engine._deriv(
        np.concatenate([x, np.zeros(engine.N_X - 14)]),  # x_p = 0 (ideal actuator)
        q.reshape(1, 4),
        qd.reshape(1, 4),
        0,
        0.0,
        ACT_IDEAL,
        f,
        np.zeros(4),
        engine.pack_body(p),
        pack_strut(p.hps),
        pack_actuator(p.actuator, p.hps),
        engine.pack_field(p.field_effects, 1000.0, p.actuator.max_flow_m3ps),
        out,
        np.zeros((engine.N_FRC, 4)),
    )
    return out[:14]


def test_a_b_e_match_the_engine_jacobian(model) -> None:  # type: ignore[no-untyped-def]
    # independent reference: central differences of the compiled nonlinear RHS at rest
    z4 = np.zeros(4)
    h = 1e-7

    def jac(fun, n: int, h: float = h) -> np.ndarray:  # type: ignore[no-untyped-def]
        cols = []
        for j in range(n):
            e = np.zeros(n)
            e[j] = h
            cols.append((fun(e) - fun(-e)) / (2 * h))
        return np.array(cols).T

    a_pos = jac(lambda e: _nonlinear_rhs(np.concatenate([e, np.zeros(7)]), z4, z4, z4), 7)
    assert np.allclose(model.A[:, :7], a_pos, rtol=1e-5, atol=1e-6)
    # velocity columns: the quadratic damper has zero slope at rest, so the nonlinear
    # Jacobian holds only the tyre damping; the linear model adds c_eq * S^T S
    a_vel = jac(lambda e: _nonlinear_rhs(np.concatenate([np.zeros(7), e]), z4, z4, z4), 7, 1e-9)
    minv = np.linalg.inv(model.M)
    c_tyre = (
        model.C - model.strut_damping_Nspm * (model.K - _tyre_k(model)) / model.strut_stiffness_npm
    )
    # atol: the central difference of c2*v*|v| at +-h is c2*h ~ 2e-4 N s/m (h = 1e-9), which
    # divided by the masses and inertias is < 1e-6; the tyre terms are exact to round-off
    assert np.allclose(a_vel[7:], -minv @ c_tyre, rtol=1e-5, atol=1e-5)
    b = jac(lambda e: _nonlinear_rhs(np.zeros(14), z4, z4, e), 4)
    assert np.allclose(model.B, b, rtol=1e-6, atol=1e-12)
    e_q = jac(lambda e: _nonlinear_rhs(np.zeros(14), e, z4, z4), 4)
    e_qd = jac(lambda e: _nonlinear_rhs(np.zeros(14), z4, e, z4), 4)
    assert np.allclose(model.E, np.hstack([e_q, e_qd]), rtol=1e-6, atol=1e-9)


def _tyre_k(model) -> np.ndarray:  # type: ignore[no-untyped-def]
    kt = get_preset("paper").sprayer.tyre_stiffness_npm
    k = np.zeros((7, 7))
    k[3:, 3:] = kt * np.eye(4)
    return k


def test_to_discrete_is_the_matrix_exponential(model) -> None:  # type: ignore[no-untyped-def]
    dt = 1e-3
    d = model.to_discrete(dt)
    assert np.allclose(d.Ad, expm(model.A * dt), rtol=1e-9, atol=1e-12)
    # ZOH input matrix: int_0^dt expm(A s) ds B, via the augmented exponential
    aug = np.zeros((18, 18))
    aug[:14, :14] = model.A * dt
    aug[:14, 14:] = model.B * dt
    assert np.allclose(d.Bd, expm(aug)[:14, 14:], rtol=1e-9, atol=1e-15)
    with pytest.raises(ParameterError, match="dt_s"):
        model.to_discrete(0.0)


def test_modes_name_the_body_modes(model) -> None:  # type: ignore[no-untyped-def]
    body = {m.dominant_state for m in model.modes() if 2.0 < m.damped_frequency_hz < 5.0}
    assert {"z_b", "pitch"} <= body
    assert model.state_names == STATE_NAMES
    assert list(model.modes_frame().columns)[:3] == [
        "natural_frequency_hz",
        "damped_frequency_hz",
        "damping_ratio",
    ]
