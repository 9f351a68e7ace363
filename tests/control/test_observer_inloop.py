"""The extended Kalman observer inside the closed loop (skyhook-ekf, lqr-ekf): it runs, it is
deterministic, it tracks the body heave rate at least as well as the linear observer on the
same road, and with the linear strut it is the linear steady-state observer (within 1e-6)."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.control import observer_kernel as ok
from fieldkit.control import observer_nonlinear_kernel as onk
from fieldkit.control.gains import tuned_skyhook
from fieldkit.control.kernels import KIND_LQR_EKF, KIND_SKYHOOK, KIND_SKYHOOK_EKF
from fieldkit.control.linear import Lqr, Skyhook
from fieldkit.control.linear_kernel import D_EST_HEAVE_RATE, D_EST_PITCH_RATE, D_EST_ROLL_RATE
from fieldkit.control.observer import KalmanTuning
from fieldkit.control.observer_nonlinear import NonlinearTuning, inloop_tuning
from fieldkit.control.registry import NAMES, get_controller
from fieldkit.core.errors import ParameterError
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.profile import make_wheel_inputs
from fieldkit.sim.engine import simulate
from fieldkit.sim.result import SimulationResult

PLANT = get_preset("paper")
V20 = 20.0 / 3.6
SKIP = 1000
"""Samples left out of the error (the first second: the road fades in)."""


@pytest.fixture(scope="module")
def road():  # type: ignore[no-untyped-def]
    return make_wheel_inputs("class-d", V20, 4.0, seed=5, convention="paper")


@pytest.fixture(scope="module")
def valve_runs(road) -> dict[str, SimulationResult]:  # type: ignore[no-untyped-def]
    out = {}
    for obs in ("linear", "nonlinear"):
        ctrl = tuned_skyhook(PLANT, "valve", observer=obs, ekf_actuator="valve")
        out[obs] = simulate(PLANT, road, ctrl, actuator="valve")
    return out


def _heave_error(res: SimulationResult) -> float:
    """RMS error of the in-loop heave-rate estimate against the engine's truth [m/s]."""
    err = res.diagnostics[SKIP:, D_EST_HEAVE_RATE] - res.x[SKIP:, 7]
    return float(np.sqrt(np.mean(err**2)))


def test_skyhook_ekf_runs_on_the_valve_and_names_its_observer(
    valve_runs: dict[str, SimulationResult],
) -> None:
    res = valve_runs["nonlinear"]
    assert np.all(np.isfinite(res.act_cmd_n))
    assert np.abs(res.act_cmd_n).max() > 100.0
    desc = res.metadata["controller"]
    assert desc["name"] == "skyhook-ekf"
    assert desc["observer_kind"] == "nonlinear"
    assert desc["observer_filter"] == "extended Kalman (nonlinear strut, valve oil states)"
    assert desc["observer_nonlinear"]["valve"] is True
    lin = valve_runs["linear"].metadata["controller"]
    assert (lin["name"], lin["observer_kind"]) == ("skyhook", "linear")
    # the estimate it logs is the one it controls on: body rates in the free D slots
    est = res.diagnostics[SKIP:, [D_EST_HEAVE_RATE, D_EST_PITCH_RATE, D_EST_ROLL_RATE]]
    true = res.x[SKIP:, 7:10]
    for j in range(3):
        assert np.corrcoef(est[:, j], true[:, j])[0, 1] > 0.95


def test_skyhook_ekf_is_deterministic(road, valve_runs: dict[str, SimulationResult]) -> None:  # type: ignore[no-untyped-def]
    again = simulate(
        PLANT, road, tuned_skyhook(PLANT, "valve", observer="nonlinear"), actuator="valve"
    )
    first = valve_runs["nonlinear"]
    assert again.act_cmd_n.tobytes() == first.act_cmd_n.tobytes()
    assert again.diagnostics.tobytes() == first.diagnostics.tobytes()
    assert again.x.tobytes() == first.x.tobytes()


def test_ekf_tracks_the_heave_rate_at_least_as_well_as_the_linear_observer(
    valve_runs: dict[str, SimulationResult],
) -> None:
    e_nl = _heave_error(valve_runs["nonlinear"])
    e_lin = _heave_error(valve_runs["linear"])
    rms = float(np.sqrt(np.mean(valve_runs["nonlinear"].x[SKIP:, 7] ** 2)))
    assert e_nl <= e_lin
    assert e_nl < 0.2 * rms  # and it tracks: under a fifth of the signal


def test_linear_strut_in_the_loop_is_the_linear_observer(road) -> None:  # type: ignore[no-untyped-def]
    """No Eq. (1) residual, no valve states, the linear filter's sensors and force noise,
    started at its steady-state covariance: the EKF's recursion is the steady-state
    Kalman filter, so the closed loops agree (ideal actuator)."""
    kal = KalmanTuning(sensors=("corner_acc", "gyro"), force_noise_n=1500.0)
    gains = (40e3, 200e3, 80e3, 0.0)
    lin = Skyhook(PLANT, *gains, tuning=kal)
    ntun = NonlinearTuning(
        kalman=kal, sensors=kal.sensors, force_noise_n=kal.force_noise_n, strut="linear"
    )
    ekf = Skyhook(PLANT, *gains, tuning=kal, observer="nonlinear", ekf_tuning=ntun)
    assert (lin.kind, ekf.kind) == (KIND_SKYHOOK, KIND_SKYHOOK_EKF)
    a = simulate(PLANT, road, lin, actuator="ideal", duration_s=2.5)
    b = simulate(PLANT, road, ekf, actuator="ideal", duration_s=2.5)
    for got, want in ((b.act_cmd_n, a.act_cmd_n), (b.diagnostics[:, 4:7], a.diagnostics[:, 4:7])):
        scale = np.abs(want).max(axis=0)
        assert np.all(scale > 0.0)
        np.testing.assert_allclose(got / scale, want / scale, rtol=0.0, atol=1e-6)


def test_lqr_ekf_by_name_on_the_ideal_actuator(road) -> None:  # type: ignore[no-untyped-def]
    assert {"skyhook-ekf", "lqr-ekf"} <= set(NAMES)
    ctrl = get_controller("lqr-ekf", actuator="ideal")
    assert isinstance(ctrl, Lqr)
    assert ctrl.kind == KIND_LQR_EKF
    assert ctrl.name == "lqr-ekf"
    assert ctrl.ekf_tuning is not None
    assert not ctrl.ekf_tuning.valve
    res = simulate(PLANT, road, ctrl, actuator="ideal", duration_s=2.0)
    assert np.all(np.isfinite(res.act_cmd_n))
    assert np.abs(res.act_cmd_n).max() > 10.0
    assert res.metadata["controller"]["observer_filter"] == "extended Kalman (nonlinear strut)"


def test_inloop_layout_and_options() -> None:
    ctrl = tuned_skyhook(PLANT, "valve", observer="nonlinear")
    mdl = ctrl.ekf_model
    assert mdl is not None
    assert mdl.n == 22
    po = ctrl.observer_params
    assert po.size == onk.inloop_packed_size(mdl.n, mdl.m)
    s0 = ctrl.initial_state()
    assert s0.size == onk.inloop_state_size(mdl.n, mdl.m)
    p0 = s0[ok.OBS_X + mdl.n : ok.OBS_X + mdl.n + mdl.n**2].reshape(mdl.n, mdl.n)
    np.testing.assert_array_equal(p0, mdl.p_post)
    assert inloop_tuning(ctrl.tuning, "ideal").valve is False
    with pytest.raises(ParameterError, match="observer"):
        Skyhook(PLANT, observer="unscented")
    with pytest.raises(ParameterError, match="actuator"):
        Skyhook(PLANT, observer="nonlinear", ekf_actuator="hydraulic")
