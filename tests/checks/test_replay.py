"""Open-loop controller replay (fieldkit.checks.replay) on synthetic runs."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from fieldkit.checks.replay import lag_by_xcorr, replay_open_loop
from fieldkit.control.registry import get_controller
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
from fieldkit.plant.params import get_preset
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")
K = "afsa-bp-ts"


@pytest.fixture(scope="module")
def noisy() -> Synthetic:
    return synthetic_run(PLANT, get_controller(K, plant=PLANT), duration_s=10.0, seed=3, name=K)


@pytest.fixture(scope="module")
def clean() -> Synthetic:
    ctrl = get_controller(K, plant=PLANT)
    return synthetic_run(PLANT, ctrl, duration_s=10.0, seed=3, name=K, noise=False)


@pytest.fixture(scope="module")
def at_rate() -> Synthetic:
    """Recorded at the controller's own rate: the replay sees every sample the loop saw."""
    ctrl = get_controller(K, plant=PLANT)
    return synthetic_run(PLANT, ctrl, duration_s=10.0, seed=3, name=K, noise=False,
                         run_hz=ctrl.rate_hz)  # fmt: skip


def relative_error(m: Any) -> float:
    """RMS error over the RMS of the logged command [-]: the shipped controllers command
    13 V RMS under the valve, so an error in volts says nothing without that scale."""
    return float(m["rms_error_v"] / m["rms_logged_v"])


def test_replay_at_the_controller_rate_reproduces_the_loop(at_rate: Synthetic) -> None:
    # the check of the replay's own code (rate, observer layout, valve driver state): with
    # every tick's measurements it reproduces the loop but for the controller's start-up
    # from rest and the Savitzky-Golay strut velocity the driver reads instead of the
    # true one (measured 2.0 % RMS, r = 0.9998, 99.2 % within 1 V at the 1 kHz tick)
    m = replay_open_loop(at_rate.run, K, PLANT).agreement().loc["mean"]
    assert relative_error(m) < 0.03
    assert m["correlation"] > 0.999
    assert m["within_tolerance"] > 0.98
    assert abs(m["lag_s"]) < 1e-3
    # a controller of another family replayed on the same record, skyhook: 64 % RMS,
    # r = 0.79, 14 % within 1 V, far outside the bounds above. The fuzzy siblings are not:
    # bp-ts 2.6 %, ts-fixed 3.2 %, vu-ts 4.4 % (r > 0.999), since under the valve the
    # expansion factors move the command little (J by 0.04 %, fieldkit study limits).
    other = replay_open_loop(at_rate.run, "skyhook", PLANT).agreement().loc["mean"]
    assert relative_error(other) > 0.3
    assert other["within_tolerance"] < 0.5
    sibling = replay_open_loop(at_rate.run, "ts-fixed", PLANT).agreement().loc["mean"]
    assert relative_error(m) < relative_error(sibling) < 0.1


def test_same_controller_agrees_without_noise(clean: Synthetic) -> None:
    m = replay_open_loop(clean.run, K, PLANT).agreement().loc["mean"]
    # at 200 Hz the replay misses what the record cannot carry: the fuzzy rules take the
    # measured accelerations directly, and under the retuned controller 2 % of their
    # power (4 % of the force command's) lies above the record's 100 Hz Nyquist frequency;
    # linear interpolation back to the 1 kHz tick also damps 50-100 Hz. Measured 9.8 % RMS
    # (1.24 V on 12.6 V), r = 0.995 (the test above shows the code itself is exact);
    # a controller of another family is far outside (lqr 47 %, r = 0.88; skyhook 64 %,
    # r = 0.78). bp-ts and ts-fixed (9.8 %, r > 0.99) are not separable at this rate: the
    # expansion factors move J by 0.04 % (fieldkit study limits).
    assert relative_error(m) < 0.22
    assert m["correlation"] > 0.98
    assert abs(m["lag_s"]) < 2e-3
    for name in ("lqr", "skyhook"):
        other = replay_open_loop(clean.run, name, PLANT).agreement().loc["mean"]
        assert relative_error(other) > 0.35
        assert other["correlation"] < 0.95


def test_same_controller_agrees_with_sensor_noise(noisy: Synthetic) -> None:
    rep = replay_open_loop(noisy.run, K, PLANT)
    m = rep.agreement().loc["mean"]
    # the loop saw the noise at each 1 kHz tick, the replay its 200 Hz samples
    # interpolated back, on top of the 200 Hz loss above (measured 15.9 % RMS, r = 0.987)
    assert relative_error(m) < 0.27
    assert m["correlation"] > 0.96
    assert abs(m["lag_s"]) < 5e-3
    assert rep.meta["zero_filled"]  # unsprung accelerometers are not in the run
    frame = rep.to_pandas()
    assert list(frame.columns[:3]) == ["t", "replayed_v_fl", "logged_v_fl"]
    assert "RMS error" in str(rep)


def test_other_controller_disagrees(noisy: Synthetic) -> None:
    same = replay_open_loop(noisy.run, K, PLANT).agreement().loc["mean"]
    passive = replay_open_loop(noisy.run, "passive", PLANT).agreement()
    np.testing.assert_array_equal(passive.loc["fl", "rms_replayed_v"], 0.0)
    # a controller that never opens the valve: its error is the logged signal itself
    np.testing.assert_allclose(
        float(passive.loc["mean", "rms_error_v"]),
        float(passive.loc["mean", "rms_logged_v"]),
        rtol=1e-12,
    )
    assert float(passive.loc["mean", "within_tolerance"]) < float(same["within_tolerance"]) - 0.2


def test_command_leads_the_logged_spool(clean: Synthetic) -> None:
    m = replay_open_loop(clean.run, K, PLANT, logged="command").agreement().loc["mean"]
    # the spool is a 30 ms first-order lag behind the driver's command: the logged spool
    # trails the replayed command by a positive lag below the time constant
    assert 5e-3 < m["lag_s"] < 30e-3


def test_lag_by_xcorr_closed_form() -> None:
    rng = np.random.default_rng(1)
    x = rng.standard_normal(4000)
    for shift in (0, 7, -12):
        delayed = np.roll(x, shift)
        # integer shift: the peak is at the shift; the parabolic refinement moves it by
        # the (random) asymmetry of the white-noise side lobes, a few 1e-3 samples
        assert lag_by_xcorr(x, delayed, 200.0) == pytest.approx(shift / 200.0, abs=0.02 / 200)
    assert np.isnan(lag_by_xcorr(x, np.zeros_like(x), 200.0))


def test_missing_channels_are_named(noisy: Synthetic) -> None:
    run = Run(meta=noisy.run.meta, data=noisy.run.data.drop(columns=["corner_acc_fr"]))
    with pytest.raises(AnalysisError, match=r"\['corner_acc_fr'\], which controller"):
        replay_open_loop(run, K, PLANT)
    run = Run(meta=noisy.run.meta, data=noisy.run.data.drop(columns=["valve_cmd_rl"]))
    with pytest.raises(AnalysisError, match="valve_cmd_rl"):
        replay_open_loop(run, K, PLANT)
    with pytest.raises(ParameterError, match="logged = 'x'"):
        replay_open_loop(noisy.run, K, PLANT, logged="x")
