"""Kalman observer: DARE gain, kernel vs a second implementation, estimation accuracy."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from filterpy.kalman import KalmanFilter

from fieldkit.control import observer_kernel as ok
from fieldkit.control.observer import KalmanObserver, KalmanTuning, build_model
from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult
from fieldkit.control.tracking import tracking_index
from fieldkit.core import signals as sig
from fieldkit.core.errors import AnalysisError, ControllerError, ParameterError
from tests.control.sevendof_helpers import sevendof

DT = 1e-3


def _observer(tuning: KalmanTuning | None = None) -> KalmanObserver:
    m = sevendof()
    tun = tuning or KalmanTuning()
    return KalmanObserver(build_model(m.a, m.b, m.e_q, m.e_qd, m.cx, m.cy, tun), tun, DT)


def _simulate(obs: KalmanObserver, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Draw a record from the observer's own discrete model (process and sensor noise)."""
    d = obs.disc
    mdl = d.model
    rng = np.random.default_rng(seed)
    lq = np.linalg.cholesky(d.qd + 1e-30 * np.eye(mdl.n))
    lr = np.sqrt(np.diag(d.r))
    x = np.zeros(mdl.n)
    y = np.zeros((n, sig.N_Y))
    truth = np.zeros((n, ok.N_OUT))
    for k in range(n):
        x = d.ad @ x + lq @ rng.standard_normal(mdl.n)
        y[k, mdl.y_index] = mdl.c @ x + lr * rng.standard_normal(mdl.m)
        truth[k] = mdl.h @ x
    return y, truth


def test_steady_state_gain_solves_the_dare_and_matches_filterpy() -> None:
    obs = _observer()
    d = obs.disc
    c, r, a, q = d.model.c, d.r, d.ad, d.qd
    p = d.p_pred
    # DARE residual, written out by hand: P = A P A' - A P C'(C P C' + R)^-1 C P A' + Q
    s = c @ p @ c.T + r
    resid = a @ p @ a.T - a @ p @ c.T @ np.linalg.solve(s, c @ p @ a.T) + q - p
    assert np.max(np.abs(resid)) < 1e-9 * np.max(np.abs(p))
    np.testing.assert_allclose(p, scipy.linalg.solve_discrete_are(a.T, c.T, q, r), rtol=1e-9)
    # the DARE solution is the fixed point of filterpy's own covariance recursion: started
    # at the steady-state a-posteriori covariance, its gain is K at every step
    kf = KalmanFilter(dim_x=d.model.n, dim_z=d.model.m)
    kf.F, kf.H, kf.Q, kf.R = a, c, q, r
    kf.P = d.p_post.copy()
    for _ in range(20):
        kf.predict()
        kf.update(np.zeros((d.model.m, 1)))
        np.testing.assert_allclose(kf.K, obs.gain, rtol=1e-6, atol=1e-8 * np.abs(obs.gain).max())
    # and started elsewhere it moves towards K (the slowest covariance modes take minutes,
    # see KalmanTuning.p0_scale, so only the approach is checked, not the limit)
    kf.P = 2.0 * d.p_post
    gaps = []
    for i in range(2000):
        kf.predict()
        kf.update(np.zeros((d.model.m, 1)))
        if i in (0, 1999):
            gaps.append(np.abs(kf.K - obs.gain).max())
    assert gaps[1] < 0.1 * gaps[0]


def test_discretisation_matches_a_fine_euler_integral() -> None:
    """Van Loan Qd and ZOH Bd against a brute-force quadrature of their definitions."""
    obs = _observer()
    d = obs.disc
    mdl = d.model
    tun = obs.tuning
    qc = np.concatenate([mdl.qc[:4], np.full(4, tun.force_noise_n**2 * DT)])
    taus = (np.arange(400) + 0.5) * DT / 400  # midpoint rule, error O(h^2) ~ 1e-6 rel
    qd = np.zeros_like(d.qd)
    bd = np.zeros_like(d.bd)
    gq = mdl.g @ np.diag(qc) @ mdl.g.T
    for tau in taus:
        ea = scipy.linalg.expm(mdl.a * tau)
        qd += ea @ gq @ ea.T * (DT / 400)
        bd += ea @ mdl.b * (DT / 400)
    np.testing.assert_allclose(d.qd, qd, rtol=1e-4, atol=1e-6 * np.max(np.abs(qd)))
    np.testing.assert_allclose(d.bd, bd, rtol=1e-4, atol=1e-6 * np.max(np.abs(bd)))


def test_kernel_step_matches_a_numpy_second_implementation() -> None:
    """The kernel runs the fused recursion x = F x + G u + K y with a sparse H; the
    reference is the two-stage predictor-corrector form. They differ by rounding only:
    over 50 steps of a contracting recursion, relative 1e-9 is ~1e6 ulp of margin."""
    rng = np.random.default_rng(7)
    n, m = 6, 3
    ad = 0.3 * rng.standard_normal((n, n))
    bd = rng.standard_normal((n, 4))
    c = rng.standard_normal((m, n))
    d = rng.standard_normal((m, 4))
    k = 0.2 * rng.standard_normal((n, m))
    h = rng.standard_normal((ok.N_OUT, n))
    h[rng.random(h.shape) < 0.7] = 0.0  # sparse, like the sprayer's output map
    idx = np.array([sig.Y_CORNER_ACC, sig.Y_PITCH_RATE, sig.Y_DEFL + 2])
    p = ok.pack_matrices(ad, bd, c, d, k, h, idx)
    off = 5  # the observer's slice sits inside a larger controller state
    s = np.zeros(off + ok.observer_state_size(p) + 3)
    x = np.zeros(n)
    for _ in range(50):
        y = rng.standard_normal(sig.N_Y)
        u = rng.standard_normal(4) * 100.0
        ok.observer_set_input(s, off, u)
        ok.observer_step(p, s, off, y)
        xp = ad @ x + bd @ u
        x = xp + k @ (y[idx] - c @ xp - d @ u)
        scale = np.max(np.abs(x))
        np.testing.assert_allclose(
            s[off + ok.OBS_X : off + ok.OBS_X + n], x, rtol=1e-9, atol=1e-12 * scale
        )
        np.testing.assert_allclose(s[off : off + ok.N_OUT], h @ x, rtol=1e-9, atol=1e-11 * scale)
    assert np.all(s[:off] == 0.0)
    assert np.all(s[off + ok.observer_state_size(p) :] == 0.0)


def test_repack_reads_the_old_layout_and_is_idempotent() -> None:
    """Model files written before the fused layout carry Ad..H only; repack restores the
    full vector, bit for bit equal to packing the same matrices now."""
    rng = np.random.default_rng(8)
    n, m = 5, 2
    mats = [rng.standard_normal(s) for s in ((n, n), (n, 4), (m, n), (m, 4), (n, m), (ok.N_OUT, n))]
    idx = np.array([sig.Y_BODY_ACC, sig.Y_DEFL])
    ad, bd, c, d, k, h = mats
    p = ok.pack_matrices(ad, bd, c, d, k, h, idx)
    old = p[: 2 + m + sum(a.size for a in mats)]
    np.testing.assert_array_equal(ok.repack(old), p)
    np.testing.assert_array_equal(ok.repack(p), p)
    with pytest.raises(ControllerError, match="needs at least"):
        ok.repack(old[:-1])


def test_pack_rejects_wrong_shapes() -> None:
    z = np.zeros
    with pytest.raises(ControllerError, match="matrix K has shape"):
        ok.pack_matrices(z((3, 3)), z((3, 4)), z((2, 3)), z((2, 4)), z((2, 3)), z((19, 3)), z(2))


def test_output_map_follows_eq5_geometry() -> None:
    obs = _observer()
    h = obs.disc.model.h
    x = np.zeros(18)
    x[7], x[8], x[9] = 0.1, 0.02, -0.03  # heave, pitch, roll rates
    x[10:14] = [0.2, 0.3, 0.4, 0.5]
    out = dict(zip(OUTPUT_NAMES, h @ x, strict=True))
    a, b, half = 2.3, 2.3, 0.95
    assert out["vs_fl"] == pytest.approx(0.1 - a * 0.02 + half * -0.03)
    assert out["vs_rr"] == pytest.approx(0.1 + b * 0.02 - half * -0.03)
    assert out["defl_rate_fr"] == pytest.approx(0.1 - a * 0.02 - half * -0.03 - 0.3)
    assert out["vu_rl"] == pytest.approx(0.4)


def test_estimates_track_as_the_riccati_solution_predicts() -> None:
    """Er on a record drawn from the observer's own model equals the Er that the
    steady-state error covariance predicts: Er = 100 (1 - sqrt(h P h' / h Sigma h'))
    with Sigma the stationary state covariance. 20 s at 1 kHz of a process whose slowest
    body mode has ~1 s correlation gives ~20 independent periods, so the sample ratio of
    norms scatters by ~1/sqrt(2*20) ~ 15 % relative on the error norm; allow 4 points of Er.
    """
    obs = _observer()
    y, truth = _simulate(obs, 20_000, seed=3)
    res = obs.run(y, truth=truth, steady_state=True)
    d = obs.disc
    c, r = d.model.c, d.r
    p_post = d.p_pred - d.p_pred @ c.T @ np.linalg.solve(c @ d.p_pred @ c.T + r, c @ d.p_pred)
    sigma = scipy.linalg.solve_discrete_lyapunov(d.ad, d.qd)
    for name in ("vs_fl", "vu_fl", "vs_rr", "vu_rr", "defl_rate_fl"):
        hrow = d.model.h[OUTPUT_NAMES.index(name)]
        er_pred = 100.0 * (1.0 - np.sqrt(hrow @ p_post @ hrow / (hrow @ sigma @ hrow)))
        assert res.er(name, t0_s=1.0) == pytest.approx(er_pred, abs=4.0), name
    # the observer must be useful at all: sprung velocity Er well above an estimate of zero
    assert res.er("vs_fl") > 60.0


def test_filterpy_path_equals_the_compiled_steady_state_path() -> None:
    """Two implementations of one filter: filterpy (started at the steady-state covariance)
    and the compiled kernel must agree to rounding; from a larger P0 they differ at the
    start and track equally well afterwards."""
    obs = _observer(KalmanTuning(p0_scale=1.0))
    y, truth = _simulate(obs, 3000, seed=5)
    u = np.random.default_rng(2).standard_normal((3000, 4)) * 500.0
    ss = obs.run(y, u, truth=truth, steady_state=True)
    tv = obs.run(y, u, truth=truth, steady_state=False)
    scale = np.std(truth, axis=0)
    assert np.all(np.max(np.abs(ss.estimate - tv.estimate), axis=0) < 1e-9 * scale)
    wide = _observer(KalmanTuning(p0_scale=10.0)).run(y, u, truth=truth)
    for name in ("vs_fl", "vu_fl"):
        assert wide.er(name, t0_s=1.0) == pytest.approx(ss.er(name, t0_s=1.0), abs=1.0)


def test_known_force_input_is_used() -> None:
    """A run driven only by a known active force, measured without noise, is tracked
    closely once the force is passed to the observer, and badly when it is withheld."""
    obs = _observer()
    d = obs.disc
    mdl = d.model
    n = 3000
    t = np.arange(n) * DT
    u = np.column_stack([3e3 * np.sin(2 * np.pi * 1.5 * t + i) for i in range(4)])
    x = np.zeros(mdl.n)
    y = np.zeros((n, sig.N_Y))
    truth = np.zeros((n, ok.N_OUT))
    for k in range(n):
        x = d.ad @ x + d.bd @ u[k]
        y[k, mdl.y_index] = mdl.c @ x + mdl.d @ u[k]
        truth[k] = mdl.h @ x
    with_u = obs.run(y, u, truth=truth, steady_state=True)
    without = obs.run(y, None, truth=truth, steady_state=True)
    assert with_u.er("vs_fl") > 99.0
    assert without.er("vs_fl") < with_u.er("vs_fl") - 5.0


def test_result_table_and_errors() -> None:
    obs = _observer()
    y, truth = _simulate(obs, 200, seed=1)
    res = obs.run(y, truth=truth, steady_state=True)
    df = res.to_pandas()
    assert list(df.columns[:3]) == ["t", "vs_fl", "vs_fl_true"]
    assert len(df) == 200
    assert res.er_table().shape == (19, 1)
    assert ObserverResult(res.t_s, res.estimate).to_pandas().shape == (200, 20)
    with pytest.raises(AnalysisError, match="no true values"):
        ObserverResult(res.t_s, res.estimate).er("vs_fl")
    with pytest.raises(ParameterError, match="valid names are"):
        res.column("vs_xx")
    with pytest.raises(AnalysisError, match=r"expected \(N, 22\)"):
        obs.run(y[:, :10])
    bad = y.copy()
    bad[5, sig.Y_CORNER_ACC] = np.nan
    with pytest.raises(AnalysisError, match="NaN"):
        obs.run(bad)
    fig = res.plot()
    assert len(fig.axes) == 2


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"road_class": "Z"}, "unknown road class 'Z'; valid names are: A, B"),
        ({"road_convention": "simulink"}, "valid names are: iso, paper"),
        ({"sensors": ("corner_acc", "lidar")}, r"unknown or empty sensor groups \['lidar'\]"),
        ({"speed_mps": 0.0}, "speed_mps = 0.0: must be finite and > 0"),
        ({"force_noise_n": -1.0}, "force_noise_n = -1.0"),
    ],
)
def test_tuning_validation(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        KalmanTuning(**kwargs)  # type: ignore[arg-type]


def test_road_gain_reproduces_iso_8608_psd() -> None:
    """With n_c -> 0, q = integral of gain*w, so its one-sided PSD is gain^2 S_w / (2 pi f)^2
    with S_w = 2 x (two-sided intensity); ISO 8608 asks Gd(n0) n0^2 v / f^2."""
    tun = KalmanTuning(road_class="C", speed_mps=10.0)
    s_w = 2.0 * 0.5  # "iso": two-sided intensity 1/2
    f = 3.0
    psd = tun.road_gain**2 * s_w / (2 * np.pi * f) ** 2
    assert psd == pytest.approx(256e-6 * 0.1**2 * 10.0 / f**2, rel=1e-12)


def test_extra_sensors_improve_the_estimate() -> None:
    """Adding the displacement sensors can only lower the steady-state error covariance."""
    base = _observer()
    full = _observer(KalmanTuning(sensors=("corner_acc", "gyro", "defl")))
    i = OUTPUT_NAMES.index("defl_fl")
    hb = base.disc.model.h[i]
    assert hb @ full.disc.p_pred @ hb < 0.5 * (hb @ base.disc.p_pred @ hb)


def test_tracking_index_closed_forms() -> None:
    rng = np.random.default_rng(0)
    z = rng.standard_normal(1000)
    for k in (0.0, 0.1, 0.5, -0.3, 1.0, 1.5):
        # z' = (1 - k) z  ->  ||z - z'|| = |k| ||z||  ->  Er = 100 (1 - |k|)
        assert tracking_index(z, (1.0 - k) * z) == pytest.approx(100.0 * (1.0 - abs(k)))
    t = np.arange(4000) / 1000.0  # 4 whole periods of 1 Hz
    delta = 0.4
    er = tracking_index(np.sin(2 * np.pi * t), np.sin(2 * np.pi * t - delta))
    assert er == pytest.approx(100.0 * (1.0 - 2.0 * abs(np.sin(delta / 2.0))), rel=1e-9)


def test_tracking_index_errors() -> None:
    with pytest.raises(AnalysisError, match="'vs': true and estimate must be 1-D"):
        tracking_index(np.ones(3), np.ones(4), name="vs")
    with pytest.raises(AnalysisError, match="identically zero"):
        tracking_index(np.zeros(3), np.ones(3))
    with pytest.raises(AnalysisError, match="no samples"):
        tracking_index(np.array([]), np.array([]))
    with pytest.raises(AnalysisError, match="NaN"):
        tracking_index(np.array([1.0, np.nan]), np.ones(2))


@pytest.fixture(scope="module")
def fig5():  # type: ignore[no-untyped-def]
    from fieldkit.studies.fig5 import fig5_study

    return fig5_study(3, duration_s=10.0, steady_state=True)


def test_fig5_study_on_the_nonlinear_plant(fig5) -> None:  # type: ignore[no-untyped-def]
    """The observer, designed on the linearised plant, run on the nonlinear one (Eq. 1
    strut) on class D at 20 km/h. Measured over 8 seeds x 50 s: Er 91.8 % (sprung) and
    62.7 % (unsprung), spread +-1.5 points. The floors sit ~10 points lower, room for one
    10 s realisation, and far above what an estimate without the accelerometers gets
    (Er of a zero estimate is 0 %)."""
    assert fig5.er_sprung_pct > 80.0
    assert fig5.er_unsprung_pct > 50.0
    table = fig5.to_pandas()
    assert table.loc["sprung velocity", "paper_er_pct"] == 79.22
    assert table.loc["unsprung velocity", "paper_er_pct"] == 81.62
    assert table.loc["sprung velocity", "fieldkit_er_pct"] == fig5.er_sprung_pct
    corners = fig5.corners()
    assert corners.loc["fl", "sprung_er_pct"] == pytest.approx(fig5.er_sprung_pct)
    assert np.all(corners["sprung_er_pct"] > 80.0)
    assert len(fig5.plot().axes) == 2


def test_fig5_study_is_deterministic(fig5) -> None:  # type: ignore[no-untyped-def]
    from fieldkit.studies.fig5 import fig5_study

    again = fig5_study(3, duration_s=10.0, steady_state=True)
    assert again.er_sprung_pct == fig5.er_sprung_pct
    np.testing.assert_array_equal(again.observer.estimate, fig5.observer.estimate)
