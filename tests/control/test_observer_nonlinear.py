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


def _friction_model(covariance: str = "ekf", friction_n: float = 400.0):  # type: ignore[no-untyped-def]
    """The observer of the paper plant with seal friction (Coulomb ``friction_n`` [N] and a
    viscous part), one sub-step per period, pressures read."""
    from fieldkit.plant.field import FieldEffects, apply_effects

    viscous = 500.0 if friction_n else 0.0
    plant = apply_effects(
        PLANT, FieldEffects(seal_friction_n=friction_n, seal_viscous_Nspm=viscous)
    )
    tun = NonlinearTuning(valve=True, covariance=covariance, max_substep_s=0.005)
    return NonlinearObserver(plant, tun, 0.005).model


def _state(mdl, seed: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    x = np.zeros(mdl.n)
    x[:14] = rng.normal(0.0, [0.02, 0.01, 0.01, *[0.01] * 4, 0.1, 0.05, 0.05, *[0.3] * 4])
    x[mdl.xp_idx] = rng.normal(0.0, 0.01, 4)
    return x


def test_friction_residual_is_the_seal_friction_and_its_jacobian() -> None:
    """The observer's seal friction is the field vehicle's closed form
    (:func:`fieldkit.plant.field.seal_friction` at the compression velocity) and its
    Jacobian the finite-difference one; on the design model it is zero."""
    from fieldkit.plant.field import FRICTION_VELOCITY_MPS, seal_friction

    mdl = _friction_model()
    x = _state(mdl, 5)
    fr, jac = np.zeros(4), np.zeros((4, mdl.n))
    nk.friction_residual(x, mdl.geo_v, mdl.cfg, fr, jac)
    v_l = -(mdl.geo_v @ x)
    want = [seal_friction(v, 400.0, 500.0, FRICTION_VELOCITY_MPS) for v in v_l]
    np.testing.assert_allclose(fr, want, rtol=1e-12)
    for j in range(mdl.n):
        h = 1e-7
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        fp, fm = np.zeros(4), np.zeros(4)
        nk.friction_residual(xp, mdl.geo_v, mdl.cfg, fp, np.zeros_like(jac))
        nk.friction_residual(xm, mdl.geo_v, mdl.cfg, fm, np.zeros_like(jac))
        np.testing.assert_allclose(jac[:, j], (fp - fm) / (2 * h), rtol=1e-5, atol=1e-3)
    none = _friction_model(friction_n=0.0)
    nk.friction_residual(x, none.geo_v, none.cfg, fr, jac)
    assert not fr.any()
    assert not jac.any()


def test_friction_moves_the_body_but_not_the_chamber_pressures() -> None:
    """Second implementation of one filter step with seal friction (steady-gain mode): the
    prediction is the friction-free model's under the friction as a known force, and the
    innovation of a chamber pressure leaves the friction out while that of a strut-top
    accelerometer carries it."""
    mdl = _friction_model("steady")
    free = _friction_model("steady", friction_n=0.0)
    x0 = _state(mdl, 6)
    s = np.array([0.3, -0.2, 0.0, 0.6])

    def step(m, x, u, y):  # type: ignore[no-untyped-def]
        x = x.copy()
        p = m.p_post.copy()
        nk.ekf_step(
            x, p, y, u, s, m.ad, m.bd, m.ad_s, m.bd_s, m.qd, m.c, m.d, m.y0, m.r, m.k_ss,
            m.geo_d, m.geo_v, m.xp_idx, m.f0, m.cfg, m.sp, m.ap,
            nk.empty_work(m.n, m.m, 4), np.zeros(m.n, dtype=np.int64),
        )  # fmt: skip
        return x

    fr0 = np.zeros(4)
    nk.friction_residual(x0, mdl.geo_v, mdl.cfg, fr0, np.zeros((4, mdl.n)))
    nan = np.full(mdl.m, np.nan)
    pred = step(mdl, x0, np.zeros(4), nan)  # no reading: the prediction alone
    np.testing.assert_allclose(pred, step(free, x0, fr0, nan), rtol=1e-12, atol=1e-15)
    # the predicted readings, by hand: y = C x + D (u + r(x)) + y0 (+ D f(x) off the pressures)
    rr, vp = np.zeros(4), np.zeros(4)
    # the flow of the period's start is held over the update: evaluate it there
    nk.strut_residual(x0, s, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg, mdl.sp,
                      mdl.ap, np.zeros(4), np.zeros((4, mdl.n)), vp)  # fmt: skip
    nk.strut_residual(pred, s, mdl.geo_d, mdl.geo_v, mdl.xp_idx, mdl.f0, mdl.cfg, mdl.sp,
                      mdl.ap, rr, np.zeros((4, mdl.n)), vp, True)  # fmt: skip
    frp = np.zeros(4)
    nk.friction_residual(pred, mdl.geo_v, mdl.cfg, frp, np.zeros((4, mdl.n)))
    p_row = int(mdl.cfg[nk.CFG_P_ROW])
    assert list(mdl.y_index[p_row : p_row + 4]) == [sig.Y_PRESSURE + i for i in range(4)]
    acc_row = int(np.flatnonzero(mdl.y_index == sig.Y_CORNER_ACC)[0])
    for row, with_friction in ((p_row + 1, False), (acc_row, True)):
        y = nan.copy()
        y[row] = 0.0
        force = rr + (frp if with_friction else 0.0)
        innov = -(mdl.c[row] @ pred + mdl.d[row] @ force + mdl.y0[row])
        np.testing.assert_allclose(
            step(mdl, x0, np.zeros(4), y), pred + mdl.k_ss[:, row] * innov, rtol=1e-9, atol=1e-12
        )
        assert abs(mdl.d[row] @ frp) > 1e-3  # the friction would show in this row
