"""Skyhook and LQR: allocation, kernels vs a second implementation, LQR closed forms,
closed-loop benefit on the ideal actuator, packing, errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from fieldkit.control import linear_kernel as lk
from fieldkit.control import observer_kernel as ok
from fieldkit.control.gains import force_limit, peer_tuning, shipped_gains, tuned_lqr, tuned_skyhook
from fieldkit.control.kernels import KIND_LQR, KIND_SKYHOOK, control_step
from fieldkit.control.linear import (
    Lqr,
    LqrWeights,
    Skyhook,
    allocation_matrix,
    lqr_cost_matrices,
    lqr_gain,
)
from fieldkit.control.observer import KalmanTuning, observer_pack
from fieldkit.core import signals as sig
from fieldkit.core.errors import ControllerError, ParameterError
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate
from fieldkit.sim.tuning.linear import eq12_cost, tune_skyhook

PLANT = get_preset("paper")


def test_allocation_is_the_minimum_norm_exact_split() -> None:
    cx = np.array([-2.3, -2.3, 2.3, 2.3])
    cy = np.array([0.95, -0.95, 0.95, -0.95])
    w = allocation_matrix(cx, cy)
    tt = np.vstack([np.ones(4), cx, cy])
    np.testing.assert_allclose(tt @ w, np.eye(3), atol=1e-12)
    # minimum norm: W's columns lie in the row space of T' (orthogonal to the warp mode)
    warp = np.array([1.0, -1.0, -1.0, 1.0])
    np.testing.assert_allclose(warp @ w, 0.0, atol=1e-12)
    # symmetric sprayer: a heave force splits equally, F/4 per corner (closed form)
    np.testing.assert_allclose(w[:, 0], 0.25)


def _numpy_observer(p_obs: np.ndarray):  # type: ignore[no-untyped-def]
    """Unpack an observer vector into numpy matrices (independent of the kernel)."""
    n, m = int(p_obs[0]), int(p_obs[1])
    o = 2
    idx = p_obs[o : o + m].astype(int)
    o += m
    mats = []
    for shape in ((n, n), (n, 4), (m, n), (m, 4), (n, m), (ok.N_OUT, n)):
        size = shape[0] * shape[1]
        mats.append(p_obs[o : o + size].reshape(shape))
        o += size
    # the fused recursion and the sparse H follow: n*n + n*4 + 1 + 3*nnz(H) values
    nnz = int(np.count_nonzero(mats[5]))
    assert p_obs.size == o + n * n + n * 4 + 1 + 3 * nnz
    return idx, *mats


def _drive(kind: int, p: np.ndarray, s: np.ndarray, ys: np.ndarray) -> np.ndarray:
    u = np.zeros(4)
    d = np.zeros(sig.N_D)
    out = np.zeros((ys.shape[0], 4))
    for k, y in enumerate(ys):
        control_step(kind, p, s, y, 1e-3, u, d)
        out[k] = u
    assert d[sig.D_MODE] == 1.0
    return out


def _measurements(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    ys = np.zeros((n, sig.N_Y))
    ys[:, sig.Y_CORNER_ACC : sig.Y_CORNER_ACC + 4] = rng.standard_normal((n, 4))
    ys[:, sig.Y_PITCH_RATE : sig.Y_ROLL_RATE + 1] = 0.05 * rng.standard_normal((n, 2))
    return ys


def test_skyhook_kernel_matches_a_numpy_second_implementation() -> None:
    ctrl = Skyhook(PLANT, 30e3, 2e5, 5e4, 2e4, f_max_n=3e3)
    p = ctrl.pack()
    idx, ad, bd, c, dm, k, h = _numpy_observer(p[lk.SK_OBS :])
    ys = _measurements(400, seed=11)
    got = _drive(KIND_SKYHOOK, p, ctrl.initial_state(), ys)
    x = np.zeros(ad.shape[0])
    u = np.zeros(4)
    w = ctrl.allocation
    for kk, y in enumerate(ys):
        xp = ad @ x + bd @ u
        x = xp + k @ (y[idx] - c @ xp - dm @ u)
        out = h @ x
        g = -np.array([30e3, 2e5, 5e4]) * out[ok.OBS_BODY_RATE : ok.OBS_BODY_RATE + 3]
        u = np.clip(w @ g + 2e4 * out[ok.OBS_DEFL_RATE : ok.OBS_DEFL_RATE + 4], -3e3, 3e3)
        np.testing.assert_allclose(got[kk], u, rtol=1e-9, atol=1e-6)
    assert np.max(np.abs(got)) == pytest.approx(3e3)  # the saturation was exercised


def test_lqr_kernel_matches_a_numpy_second_implementation() -> None:
    ctrl = Lqr(PLANT, f_max_n=5e3)
    p = ctrl.pack()
    n = int(p[lk.LQ_N])
    gain = p[lk.LQ_K : lk.LQ_K + 4 * n].reshape(4, n)
    np.testing.assert_array_equal(gain, ctrl.gain)
    idx, ad, bd, c, dm, k, _h = _numpy_observer(p[lk.LQ_K + 4 * n :])
    ys = _measurements(400, seed=12)
    got = _drive(KIND_LQR, p, ctrl.initial_state(), ys)
    x = np.zeros(n)
    u = np.zeros(4)
    for kk, y in enumerate(ys):
        xp = ad @ x + bd @ u
        x = xp + k @ (y[idx] - c @ xp - dm @ u)
        u = np.clip(-gain @ x, -5e3, 5e3)
        np.testing.assert_allclose(got[kk], u, rtol=1e-9, atol=1e-6)


def test_lqr_gain_closed_form_double_integrator() -> None:
    """m x'' = u, cost q x^2 + r u^2: with v = u/m it is the unit double integrator with
    r' = r m^2, whose gain is [sqrt(q/r'), sqrt(2 sqrt(q/r'))]; so K = m [..]."""
    m, q, r = 6400.0, 4.0, 1e-8
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0 / m]])
    k, _p = lqr_gain(a, b, np.diag([q, 0.0]), np.array([[r]]))
    rp = r * m * m
    np.testing.assert_allclose(
        k[0], m * np.array([math.sqrt(q / rp), math.sqrt(2 * math.sqrt(q / rp))]), rtol=1e-9
    )


def _quarter_car() -> tuple[np.ndarray, np.ndarray]:
    """Classic 2-DOF quarter car: x = [zs - zu, zs', zu - q, zu'], active force u between
    the masses (the textbook active-suspension LQR setting)."""
    ms, mu, ks, cs, kt = 1600.0, 300.0, 84.9e3, 45e3, 7e5
    a = np.array(
        [
            [0.0, 1.0, 0.0, -1.0],
            [-ks / ms, -cs / ms, 0.0, cs / ms],
            [0.0, 0.0, 0.0, 1.0],
            [ks / mu, cs / mu, -kt / mu, -cs / mu],
        ]
    )
    b = np.array([[0.0], [1.0 / ms], [0.0], [-1.0 / mu]])
    return a, b


def test_lqr_gain_matches_hamiltonian_and_its_cost_on_a_quarter_car() -> None:
    a, b = _quarter_car()
    ca, da = a[1:2], b[1:2]  # body acceleration = ca x + da u
    q = ca.T @ ca + np.diag([1e2, 0.0, 1e3, 0.0])
    r = da.T @ da + 1e-9 * np.eye(1)
    nn = ca.T @ da
    k, p = lqr_gain(a, b, q, r, nn)
    # second implementation: stable invariant subspace of the Hamiltonian matrix
    ri = np.linalg.inv(r)
    a_t = a - b @ ri @ nn.T
    ham = np.block([[a_t, -b @ ri @ b.T], [-(q - nn @ ri @ nn.T), -a_t.T]])
    lam, vec = np.linalg.eig(ham)
    stable = vec[:, lam.real < 0]
    p_h = np.real(stable[4:] @ np.linalg.inv(stable[:4]))
    np.testing.assert_allclose(p, p_h, rtol=1e-6, atol=1e-9 * np.abs(p).max())
    np.testing.assert_allclose(k, ri @ (b.T @ p_h + nn.T), rtol=1e-6)
    # the cost of the closed loop from x0 (Lyapunov) equals x0' P x0
    acl = a - b @ k
    qcl = q - nn @ k - k.T @ nn.T + k.T @ r @ k
    x_lyap = scipy.linalg.solve_continuous_lyapunov(acl.T, -qcl)
    x0 = np.array([0.01, 0.1, 0.0, -0.2])
    assert x0 @ x_lyap @ x0 == pytest.approx(x0 @ p @ x0, rel=1e-8)
    assert np.all(np.linalg.eigvals(acl).real < 0.0)


def test_lqr_cost_matrices_weigh_the_accelerations() -> None:
    ctrl = Lqr(PLANT, LqrWeights(w_acc=(1.0, 2.0, 3.0), q_defl_pm2=0.0, q_tyre_pm2=0.0))
    q, r, nn = lqr_cost_matrices(ctrl.model, ctrl.weights)
    rng = np.random.default_rng(0)
    x, u = rng.standard_normal(ctrl.model.n), rng.standard_normal(4)
    acc = ctrl.model.a[7:10] @ x + ctrl.model.b[7:10] @ u
    want = acc @ np.diag([1.0, 2.0, 3.0]) @ acc + ctrl.weights.r_force_pn2 * u @ u
    assert x @ q @ x + 2 * x @ nn @ u + u @ r @ u == pytest.approx(want, rel=1e-9)


@pytest.fixture(scope="module")
def eval_road():  # type: ignore[no-untyped-def]
    return make_wheel_inputs("class-d", 20.0 / 3.6, 10.0, seed=7, convention="paper")


def test_skyhook_and_lqr_reduce_j_on_the_ideal_actuator(eval_road) -> None:  # type: ignore[no-untyped-def]
    """On a road they were not tuned on (seed 7) the shipped ideal-actuator gains cut J of
    Eq. (12). Training gave ~50 % for both; one 10 s realisation scatters J by ~5 %, so a
    bound of 30 % leaves room for the seed and still fails for a controller that does
    little (the untuned skyhook in parallel with the locked strut gets ~3 %)."""
    j_passive = eq12_cost(simulate(PLANT, eval_road, None, actuator="ideal"))
    for ctrl in (tuned_skyhook(PLANT, "ideal"), tuned_lqr(PLANT, "ideal")):
        sim = simulate(PLANT, eval_road, ctrl, actuator="ideal")
        j = eq12_cost(sim)
        assert j < 0.7 * j_passive, ctrl.name
        # the ideal actuator is unlimited; the peers' own start-up guard is 4 Ps*A2
        assert ctrl.f_max_n == 4.0 * PLANT.actuator.max_force_n
    # under the valve they saturate at the cylinder's force capacity Ps*A2
    assert tuned_lqr(PLANT, "valve").f_max_n == PLANT.actuator.max_force_n
    assert force_limit(PLANT, "ideal") == 4.0 * force_limit(PLANT, "valve")


def test_own_saturation_bounds_the_command(eval_road) -> None:  # type: ignore[no-untyped-def]
    ctrl = tuned_lqr(PLANT, "ideal", f_max_n=2000.0)
    sim = simulate(PLANT, eval_road, ctrl, actuator="ideal")
    assert np.max(np.abs(sim.act_cmd_n)) == pytest.approx(2000.0)


def test_pack_round_trip_and_describe() -> None:
    tun = KalmanTuning(force_noise_n=1500.0)
    sky = Skyhook(PLANT, 1.0, 2.0, 3.0, 4.0, f_max_n=5.0, tuning=tun)
    p = sky.pack()
    assert p[lk.SK_C_SKY] == 1.0
    assert p[lk.SK_C_PITCH] == 2.0
    assert p[lk.SK_C_ROLL] == 3.0
    assert p[lk.SK_C_CANCEL] == 4.0
    assert p[lk.SK_F_MAX] == 5.0
    np.testing.assert_array_equal(p[lk.SK_W : lk.SK_W + 12].reshape(4, 3), sky.allocation)
    np.testing.assert_array_equal(p[lk.SK_OBS :], observer_pack(PLANT, tun, 1e-3))
    assert sky.initial_state().size == ok.observer_state_size(p[lk.SK_OBS :])
    desc = json.loads(json.dumps(sky.describe()))
    assert desc["c_cancel_nspm"] == 4.0
    assert desc["observer"]["force_noise_n"] == 1500.0
    lqr = Lqr(PLANT, tuning=tun)
    assert lqr.pack()[lk.LQ_F_MAX] == 1e300  # inf packs as "no own limit"
    assert json.loads(json.dumps(lqr.describe()))["weights"]["r_force_pn2"] == 1e-9
    assert set(shipped_gains()["actuators"]) == {"ideal", "valve"}


def test_errors() -> None:
    with pytest.raises(ParameterError, match=r"Skyhook.c_sky_nspm = -1.0: must be finite"):
        Skyhook(PLANT, -1.0)
    with pytest.raises(ParameterError, match=r"f_max_n = 0.0: must be > 0"):
        Skyhook(PLANT, f_max_n=0.0)
    with pytest.raises(ParameterError, match=r"r_force_pn2 = 0\.0: must be > 0"):
        LqrWeights(r_force_pn2=0.0)
    with pytest.raises(ParameterError, match="valid names are: ideal, valve"):
        tuned_lqr(PLANT, "magic")
    with pytest.raises(ParameterError, match="seed 3 is in the evaluation range"):
        tune_skyhook(PLANT, "ideal", seed=3)
    a, b = _quarter_car()
    # an unstable, uncontrollable mode cannot be stabilised
    a_bad = np.block([[a, np.zeros((4, 1))], [np.zeros((1, 4)), np.ones((1, 1))]])
    b_bad = np.vstack([b, np.zeros((1, 1))])
    with pytest.raises(ControllerError, match="no stabilising solution"):
        lqr_gain(a_bad, b_bad, np.eye(5), np.eye(1))


def test_shipped_peers_carry_the_observer_they_were_tuned_with() -> None:
    """The peers' observer is designed for the training roads' PSD ("paper"), the same
    observer as the fuzzy controllers', and the gains file records it."""
    from fieldkit.sim.tuning.fuzzy import observer_for

    plant = get_preset("paper")
    for actuator in ("ideal", "valve"):
        for name in ("skyhook", "lqr"):
            entry = shipped_gains()["actuators"][actuator][name]
            assert entry["observer"]["road_convention"] == "paper"
        lqr = tuned_lqr(plant, actuator)
        assert lqr.tuning == peer_tuning("paper")
        assert tuned_skyhook(plant, actuator).tuning == lqr.tuning
        np.testing.assert_array_equal(lqr.observer_params, observer_for(plant, "paper"))
