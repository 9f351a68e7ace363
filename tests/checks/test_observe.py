"""Kalman observer on a run (fieldkit.checks.observe) against the truth of synthetic runs."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.checks.observe import (
    active_force_estimate,
    er_summary,
    measurement_matrix,
    observe_run,
    truth_outputs,
)
from fieldkit.control.registry import get_controller
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run
from fieldkit.core.signals import CORNERS
from fieldkit.plant.params import get_preset
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")


@pytest.fixture(scope="module")
def passive() -> Synthetic:
    return synthetic_run(PLANT, None, duration_s=12.0, seed=3)


@pytest.fixture(scope="module")
def active_clean() -> Synthetic:
    ctrl = get_controller("afsa-bp-ts", plant=PLANT)
    return synthetic_run(PLANT, ctrl, duration_s=8.0, seed=5, noise=False, name="afsa-bp-ts")


def _copy(run: Run) -> Run:
    return Run(meta=run.meta, data=run.data.copy(), units=dict(run.units))


def test_er_against_the_true_velocities(passive: Synthetic) -> None:
    res = observe_run(passive.run, PLANT, truth=passive.truth)
    er = er_summary(res, skip_s=1.0)
    # Fig. 5 study on this plant gives ~83 % sprung and ~50 % unsprung over 20 s (measured
    # with /tmp scripts in the H8 report); 12 s of another seed scatter a few points.
    assert float(er.loc["mean", "sprung_er_pct"]) > 75.0
    assert float(er.loc["mean", "unsprung_er_pct"]) > 40.0
    # Er is Eq. (9) on the same arrays: recompute it by hand for one corner
    sel = res.t_s >= res.t_s[0] + 1.0
    z, ze = res.truth[sel, 0], res.estimate[sel, 0]
    by_hand = (1 - np.sqrt(np.sum((z - ze) ** 2)) / np.sqrt(np.sum(z * z))) * 100
    assert float(er.loc["fl", "sprung_er_pct"]) == pytest.approx(by_hand, rel=1e-12)


def test_filterpy_and_steady_state_agree_once_converged(passive: Synthetic) -> None:
    steady = observe_run(passive.run, PLANT, filter="steady-state")
    tv = observe_run(passive.run, PLANT, filter="filterpy")
    sel = steady.t_s > 4.0
    for name in ("vs_fl", "vu_rr"):
        a, b = steady.column(name)[sel], tv.column(name)[sel]
        # same model and noise: the time-varying gain converges to the DARE gain; 5 % of
        # the signal's RMS is left for the slowly converging heave/roll-tilt modes
        assert np.sqrt(np.mean((a - b) ** 2)) < 0.05 * np.sqrt(np.mean(a * a))


def test_truth_outputs_follow_eq5(passive: Synthetic) -> None:
    t = passive.run.data["t"].to_numpy()
    true = truth_outputs(passive.truth, t, PLANT)
    # strut-top velocity = wheel velocity + strut extension rate (independent identity)
    for i, c in enumerate(CORNERS):
        vs = passive.truth[f"zu_rate_{c}"] + passive.truth[f"defl_rate_{c}"]
        np.testing.assert_allclose(true[:, i], vs, atol=1e-9)


def test_active_force_estimate_matches_the_engine(active_clean: Synthetic) -> None:
    # with the true strut velocity the estimate is the engine's own split of the strut
    # force (pressure = total / A1, Eq. 1 for the passive part): equal to rounding
    run = _copy(active_clean.run)
    for c in CORNERS:
        run.data[f"defl_vel_{c}"] = active_clean.truth[f"defl_rate_{c}"].to_numpy()
    est = active_force_estimate(run, PLANT)
    assert est is not None
    true = active_clean.truth[[f"act_force_{c}" for c in CORNERS]].to_numpy()
    assert np.abs(true).max() > 1e3  # the controller did push
    np.testing.assert_allclose(est, true, atol=1e-3 * np.abs(true).max())
    passive_run = _copy(active_clean.run)
    passive_run.data = passive_run.data.drop(columns=[f"valve_cmd_{c}" for c in CORNERS])
    assert active_force_estimate(passive_run, PLANT) is None


def test_active_run_observed(active_clean: Synthetic) -> None:
    zero = er_summary(observe_run(active_clean.run, PLANT, truth=active_clean.truth))
    est = observe_run(active_clean.run, PLANT, truth=active_clean.truth, force="estimate")
    assert est.meta["force_input"] == "pressure minus Eq. (1) strut"
    assert float(zero.loc["mean", "sprung_er_pct"]) > 70.0


def test_missing_channel_is_named(passive: Synthetic) -> None:
    run = _copy(passive.run)
    run.data = run.data.drop(columns=["corner_acc_rl"])
    with pytest.raises(AnalysisError, match=r"no channel 'corner_acc_rl'.*'corner_acc'"):
        observe_run(run, PLANT)


def test_gaps_refused_or_bridged(passive: Synthetic) -> None:
    run = _copy(passive.run)
    run.data.loc[100:120, "pitch_rate"] = np.nan
    with pytest.raises(AnalysisError, match=r"'pitch_rate': 21 NaN"):
        observe_run(run, PLANT)
    res = observe_run(run, PLANT, gaps="interpolate")
    assert res.meta["bridged_samples"] == 21
    assert np.all(np.isfinite(res.estimate))


def test_bad_options(passive: Synthetic) -> None:
    with pytest.raises(ParameterError, match="unknown filter"):
        observe_run(passive.run, PLANT, filter="ukf")
    with pytest.raises(ParameterError, match="force = 'x'"):
        observe_run(passive.run, PLANT, force="x")
    with pytest.raises(AnalysisError, match="no true values"):
        er_summary(observe_run(passive.run, PLANT))
    y = measurement_matrix(passive.run, ("gyro",))
    np.testing.assert_array_equal(y[:, 3], passive.run.data["pitch_rate"].to_numpy())
