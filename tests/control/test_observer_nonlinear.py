"""The nonlinear (extended Kalman) observer against independent references: filterpy's linear
Kalman filter, the steady-state Riccati covariance of a closed-form quarter car
(``scipy.linalg.solve_discrete_are``), finite differences of Eq. (1), and the plant."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from fieldkit.control import observer_nonlinear_kernel as nk
from fieldkit.control.observer import KalmanObserver, KalmanTuning, plant_model, van_loan
from fieldkit.control.observer_nonlinear import (
    NonlinearObserver,
    NonlinearTuning,
    SensorBias,
    SensorFilter,
    spool_from_command,
)
from fieldkit.control.tracking import band_tracking_index
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.plant.actuator import AP_TAU, pack_actuator
from fieldkit.plant.params import get_preset
from fieldkit.plant.strut import gas_force_dynamic, pack_strut, strut_force

PLANT = get_preset("paper")


def _noise_record(n: int, seed: int) -> np.ndarray:
    """White readings around zero: the filters' responses differ at once if the models do."""
    rng = np.random.default_rng(seed)
    y = np.zeros((n, sig.N_Y))
    y[:, sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4] = rng.normal(0.0, 1.0, (n, 4))
    y[:, [sig.Y_PITCH_RATE, sig.Y_ROLL_RATE]] = rng.normal(0.0, 0.05, (n, 2))
    y[:, sig.Y_DEFL : sig.Y_DEFL + 4] = rng.normal(0.0, 0.01, (n, 4))
    return y


def test_linear_strut_equals_the_linear_kalman_filter() -> None:
    """No nonlinearity, no valve: the EKF is filterpy's linear Kalman filter (within 1e-6)."""
    sensors = ("corner_acc", "gyro", "defl")
    kal = KalmanTuning(sensors=sensors, p0_scale=10.0)
    dt = 0.005
    lin = KalmanObserver(plant_model(PLANT, kal), kal, dt)
    ntun = NonlinearTuning(
        kalman=kal,
        sensors=sensors,
        force_noise_n=kal.force_noise_n,
        strut="linear",
        start="rest",
        p0_scale=kal.p0_scale,
    )
    ekf = NonlinearObserver(PLANT, ntun, dt)
    y = _noise_record(400, 1)
    u = np.random.default_rng(2).normal(0.0, 500.0, (400, 4))
    a = lin.run(y, u, steady_state=False).estimate
    b = ekf.run(y, u).estimate
    scale = np.abs(a).max(axis=0)
    assert np.all(scale > 0.0)
    np.testing.assert_allclose(b / scale, a / scale, rtol=0.0, atol=1e-6)


def _quarter_car() -> tuple[np.ndarray, ...]:
    """Closed-form quarter car on an Eq. (8)-like road: states zs, zu [m], vs, vu [m/s] and
    the road height q [m] (q' = -pole q + w); sprung acceleration and deflection measured."""
    ms, mu, k, c, kt, pole = 1900.0, 75.0, 21000.0, 1600.0, 280000.0, 2.0
    a = np.array(
        [
            [0, 0, 1, 0, 0],
            [0, 0, 0, 1, 0],
            [-k / ms, k / ms, -c / ms, c / ms, 0],
            [k / mu, -(k + kt) / mu, c / mu, -c / mu, kt / mu],
            [0, 0, 0, 0, -pole],
        ],
        dtype=float,
    )
    b = np.array([[0.0], [0.0], [1 / ms], [-1 / mu], [0.0]])
    g = np.array([[0.0], [0.0], [0.0], [0.0], [1.0]])
    c_m = np.vstack([a[2], [1.0, -1.0, 0.0, 0.0, 0.0]])
    return a, b, g, c_m


def test_both_filters_reach_the_riccati_covariance() -> None:
    from filterpy.kalman import KalmanFilter

    a, b, g, c_m = _quarter_car()
    dt = 0.002
    ad, bd, qd = van_loan(a, b, g, np.array([2e-3]), dt)
    r = np.array([0.05**2, 0.001**2])
    p_pred = scipy.linalg.solve_discrete_are(ad.T, c_m.T, qd, np.diag(r))
    s = c_m @ p_pred @ c_m.T + np.diag(r)
    p_post = p_pred - p_pred @ c_m.T @ np.linalg.solve(s, c_m @ p_pred)
    n, m, ns = 5, 2, 1
    x = np.zeros(n)
    p = np.eye(n) * 1e-2
    cfg = np.zeros(nk.N_CFG)
    cfg[nk.CFG_DT], cfg[nk.CFG_N_SUB], cfg[nk.CFG_COV] = dt, 1, nk.COV_EKF
    zeros = np.zeros((ns, n))
    work = nk.empty_work(n, m, ns)
    kf = KalmanFilter(dim_x=n, dim_z=m)
    kf.F, kf.H, kf.Q, kf.R, kf.P = ad, c_m, qd, np.diag(r), np.eye(n) * 1e-2
    for _ in range(40000):  # the slowest closed-loop mode: 0.99979 per step
        nk.ekf_step(
            x, p, np.zeros(m), np.zeros(ns), np.zeros(ns), ad, bd, ad, bd, qd, c_m,
            np.zeros((m, ns)), np.zeros(m), r, np.zeros((n, m)), zeros, zeros,
            np.full(ns, -1, dtype=np.int64), np.zeros(ns), cfg, pack_strut(PLANT.hps),
            pack_actuator(PLANT.actuator, PLANT.hps), work, np.zeros(n * (n + 1), dtype=np.int64),
        )  # fmt: skip
        kf.predict()
        kf.update(np.zeros((m, 1)))
    np.testing.assert_allclose(p, p_post, rtol=1e-6, atol=1e-14)
    np.testing.assert_allclose(kf.P, p_post, rtol=1e-6, atol=1e-14)


def test_gas_stiffness_is_the_derivative_of_eq1() -> None:
    sp = pack_strut(PLANT.hps)
    for x in (-0.05, 0.0, 0.03, 0.08):
        h = 1e-6
        fd = (gas_force_dynamic(x + h, sp) - gas_force_dynamic(x - h, sp)) / (2 * h)
        assert nk.gas_stiffness(x, sp) == pytest.approx(fd, rel=1e-6)
    # at rest it is the linearised stiffness of the plant
    assert nk.gas_stiffness(0.0, sp) == pytest.approx(PLANT.hps.stiffness_npm, rel=1e-12)


def test_residual_and_its_jacobian_against_eq1() -> None:
    """r(x) is Eq. (1) (with end stops and the oil) minus the linear strut, and dr/dx its
    finite-difference Jacobian."""
    obs = NonlinearObserver(PLANT, NonlinearTuning(valve=True), 0.005)
    mdl = obs.model
    rng = np.random.default_rng(4)
    x = np.zeros(mdl.n)
    x[:14] = rng.normal(0.0, [0.02, 0.01, 0.01, *[0.01] * 4, 0.1, 0.05, 0.05, *[0.3] * 4])
    x[mdl.xp_idx] = rng.normal(0.0, 0.01, 4)
    s = np.array([0.3, -0.2, 0.0, 0.6])
    rr, vp = np.zeros(4), np.zeros(4)
    jac = np.zeros((4, mdl.n))
    nk.strut_residual(
        x, s, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg, mdl.sp, mdl.ap, rr, jac, vp
    )
    defl, drate = mdl.geo_d @ x, mdl.geo_v @ x
    k, c = mdl.cfg[nk.CFG_K_LIN], mdl.cfg[nk.CFG_C_LIN]
    # valve closed on corner rl: exactly the passive Eq. (1) with its end stops
    passive = strut_force(PLANT.hps, -defl[2] + x[mdl.xp_idx[2]], -drate[2], end_stops=True)
    assert rr[2] == pytest.approx(
        float(passive) - (k * (x[mdl.xp_idx[2]] - defl[2]) - c * drate[2]), rel=1e-10
    )
    for j in range(mdl.n):
        h = 1e-7 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        rp, rm = np.zeros(4), np.zeros(4)
        nk.strut_residual(xp, s, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg, mdl.sp,
                          mdl.ap, rp, np.zeros_like(jac), vp)  # fmt: skip
        nk.strut_residual(xm, s, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg, mdl.sp,
                          mdl.ap, rm, np.zeros_like(jac), vp)  # fmt: skip
        fd = (rp - rm) / (2 * h)
        # the flow's own dependence on the state is left out of dr/dx (load-independent
        # compensated flow): compare on the corner whose valve is closed
        assert jac[2, j] == pytest.approx(fd[2], rel=1e-4, abs=1e-3)


def test_spool_is_the_first_order_lag_of_the_command() -> None:
    tau = float(pack_actuator(PLANT.actuator, PLANT.hps)[AP_TAU])
    dt = 0.001
    cmd = np.full((200, 4), 12.0)
    s = spool_from_command(cmd, PLANT, dt)
    t = dt * np.arange(1, 201)
    np.testing.assert_allclose(s[:, 0], 0.5 * (1 - np.exp(-t / tau)), rtol=1e-12)


def test_missing_reading_is_skipped_and_bad_input_refused() -> None:
    obs = NonlinearObserver(PLANT, NonlinearTuning(), 0.005)
    y = _noise_record(50, 3)
    y[:, sig.Y_PRESSURE : sig.Y_PRESSURE + 4] = obs.model.y0[-4:] * obs.model.y_scale[-4:]
    y[10, sig.Y_PRESSURE] = np.nan
    assert np.all(np.isfinite(obs.run(y).estimate))
    y[10, sig.Y_PRESSURE] = np.inf
    with pytest.raises(AnalysisError, match="inf"):
        obs.run(y)
    with pytest.raises(AnalysisError, match="shape"):
        obs.run(y[:, :5])


def test_tuning_refuses_bad_settings() -> None:
    with pytest.raises(ParameterError, match="besides 'pressure'"):
        NonlinearTuning(sensors=("pressure",))
    with pytest.raises(ParameterError, match="not in sensors"):
        NonlinearTuning(sensors=("corner_acc", "gyro"), filters=(SensorFilter("defl", 50.0),))
    with pytest.raises(ParameterError, match="order"):
        SensorFilter("defl", 50.0, order=3)
    with pytest.raises(ParameterError, match="sigma"):
        SensorBias("defl", 0.0)
    with pytest.raises(ParameterError, match="strut model"):
        NonlinearTuning(strut="cubic")


def test_filter_and_bias_states_are_appended() -> None:
    tun = NonlinearTuning(
        valve=True,
        filters=(SensorFilter("corner_acc", 100.0, 2), SensorFilter("defl", 50.0, 1)),
        biases=(SensorBias("pressure", 30e3),),
    )
    mdl = NonlinearObserver(PLANT, tun, 0.005).model
    # 18 linear + 4 oil + 8 accelerometer filter + 4 deflection filter + 4 pressure offsets
    assert mdl.n == 38
    assert sum(name.startswith("bias_pressure") for name in mdl.state_names) == 4
    # the offset's prior is the sensor's per-run offset (in units of the pressure noise)
    i = mdl.state_names.index(next(n for n in mdl.state_names if n.startswith("bias_")))
    assert mdl.p0[i, i] == pytest.approx((30e3 / tun.pressure_noise_pa) ** 2)


def test_band_limited_er_closed_form() -> None:
    """A 2 Hz tone lagged by delta inside the body band: Er = 100 (1 - 2 |sin(delta/2)|);
    the 10 Hz tone tracked exactly leaves the wheel-hop band Er at ~100."""
    fs, d = 200.0, 0.3
    t = np.arange(0.0, 50.0, 1.0 / fs)
    z = np.sin(2 * np.pi * 2 * t) + 0.3 * np.sin(2 * np.pi * 10 * t)
    ze = np.sin(2 * np.pi * 2 * t - d) + 0.3 * np.sin(2 * np.pi * 10 * t)
    assert band_tracking_index(z, ze, fs, (0.5, 4.0)) == pytest.approx(
        100 * (1 - 2 * abs(np.sin(d / 2))), abs=0.05
    )
    assert band_tracking_index(z, ze, fs, (5.0, 15.0)) > 99.0
    with pytest.raises(AnalysisError, match="Nyquist"):
        band_tracking_index(z, ze, fs, (5.0, 150.0))
