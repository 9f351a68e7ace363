"""The nonlinear observer on a run (fieldkit.checks.observe): the best observer a run's
sensors support, stated, and its Er against the truth of a synthetic run."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fieldkit.checks.observe import choose_observer, observe_run, recorded_tuning
from fieldkit.checks.run_checks import observer_row
from fieldkit.core.run import QualityFlag, Run
from fieldkit.plant.params import get_preset
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")


@pytest.fixture(scope="module")
def passive() -> Synthetic:
    return synthetic_run(PLANT, None, duration_s=12.0, seed=3)


def _without(run: Run, prefix: str) -> Run:
    keep = [c for c in run.data.columns if not c.startswith(prefix)]
    return Run(meta=run.meta, data=run.data[keep].copy(), units=dict(run.units))


def test_choice_follows_the_sensors(passive: Synthetic) -> None:
    kind, groups, why = choose_observer(passive.run)
    assert kind == "nonlinear"
    assert groups == ("corner_acc", "gyro", "defl", "pressure")
    assert why == "all strut sensors"
    kind, groups, why = choose_observer(_without(passive.run, "pressure_"))
    assert (kind, groups) == ("linear", ("corner_acc", "gyro"))
    assert "pressure" in why
    flagged = Run(
        meta=passive.run.meta,
        data=passive.run.data,
        quality=[QualityFlag("dropout", "disp_fl", "dead sensor", "error")],
    )
    kind, groups, why = choose_observer(flagged)
    assert kind == "nonlinear"
    assert "defl" not in groups
    assert "defl" in why


def test_nonlinear_observer_tracks_the_wheels(passive: Synthetic) -> None:
    """The synthetic run's sensors are unfiltered and unbiased, with the white noise of the
    KalmanTuning defaults: the observer is told so."""
    from fieldkit.control.observer import KalmanTuning

    rec = recorded_tuning(passive.run, PLANT)
    default = KalmanTuning()
    kal = replace(
        rec.kalman,
        acc_noise_mps2=default.acc_noise_mps2,
        gyro_noise_radps=default.gyro_noise_radps,
        defl_noise_m=default.defl_noise_m,
    )
    tun = replace(rec, kalman=kal, filters=(), biases=())
    from fieldkit.checks.observe import observe_run_nonlinear

    res = observe_run_nonlinear(passive.run, PLANT, tun, truth=passive.truth)
    t0 = float(res.t_s[0]) + 1.0
    rep = res.er_report(t0)
    lin = observe_run(passive.run, PLANT, truth=passive.truth).er_report(t0)
    # 200 Hz readings with the 1 kHz white noise of the Fig. 5 study: the wheels still come
    # out far better than from the linear filter, the body band above 90 % (docs/control.md)
    unsprung = float(rep["er_pct"].to_dict()["unsprung velocity"])
    assert unsprung > float(lin["er_pct"].to_dict()["unsprung velocity"]) + 10.0
    for q in ("sprung velocity", "unsprung velocity"):
        assert float(rep["body_band_er_pct"].to_dict()[q]) > 90.0
    assert set(rep.index) >= {"strut deflection", "heave rate", "roll rate"}


def test_observer_row_states_the_choice(passive: Synthetic, tmp_path) -> None:  # type: ignore[no-untyped-def]
    path = tmp_path / "truth.parquet"
    passive.truth.to_parquet(path)
    row = observer_row(_without(passive.run, "pressure_"), PLANT, path, observer="auto")
    assert row["error"] == ""
    assert str(row["observer"]).startswith("linear (without pressure")
    detail = row["detail"]
    assert isinstance(detail, list)
    assert len(detail) == 7
    assert {"er_fl", "body_band_er_pct", "wheel_band_er_pct"} <= set(detail[0])
    assert np.isfinite(float(row["er_unsprung_wheel_band_pct"]))  # type: ignore[arg-type]


def test_heave_channel_takes_the_low_band_from_the_accelerometers() -> None:
    """Closed form: a corner velocity of sines, its derivative read with an offset, and a
    filter estimate wrong by a 0.2 Hz heave and a start transient: the fusion returns the
    true velocity where the filter was wrong, and keeps the filter above the crossover; the
    unsprung velocity takes the same correction."""
    from fieldkit.checks.observe import HEAVE_CROSSOVER_HZ, HEAVE_SETTLE_S, heave_channel
    from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult

    fs = 200.0
    t = np.arange(int(50.0 * fs)) / fs
    w = 2.0 * np.pi * np.array([0.15, 0.4, 1.3, 9.0])
    amp = np.array([0.02, 0.03, 0.05, 0.01])
    v = (amp[:, None] * np.sin(w[:, None] * t)).sum(0)
    acc = (amp[:, None] * w[:, None] * np.cos(w[:, None] * t)).sum(0) + 0.03
    acc -= acc.mean()  # the run mean removed, as observe_run_nonlinear does
    wrong = 0.01 * np.sin(2.0 * np.pi * 0.2 * t) + 0.2 * np.exp(-t / 0.7)
    hop = 0.002 * np.sin(2.0 * np.pi * 12.0 * t)  # the filter's own wheel-hop error
    est = np.zeros((t.size, len(OUTPUT_NAMES)))
    col = OUTPUT_NAMES.index("vs_fl")
    est[:, col] = v + wrong + hop
    col_u = OUTPUT_NAMES.index("vu_fl")
    rate = 0.04 * np.sin(2.0 * np.pi * 11.0 * t)  # the deflection rate, estimated exactly
    est[:, col_u] = est[:, col] - rate  # the filter's vs error is in its vu too
    accs = np.zeros((t.size, 4))
    accs[:, 0] = acc
    accs[:, 1] = np.nan  # a corner with a gap keeps the filter's estimate
    out, done = heave_channel(ObserverResult(t, est), accs, fs)
    assert done == ["fl", "rl", "rr"]  # fr: NaN reading; rl, rr: zero acceleration
    err = out.estimate[:, col] - v
    after = t >= HEAVE_SETTLE_S
    # the 0.2 Hz error and the transient go; the 12 Hz one (above the crossover) stays
    assert HEAVE_CROSSOVER_HZ < 12.0
    assert np.sqrt(np.mean((err - hop)[after] ** 2)) < 1e-3
    assert np.sqrt(np.mean((err - hop) ** 2)) < 2e-3
    np.testing.assert_array_equal(out.estimate[:, col + 1], est[:, col + 1])
    # the unsprung velocity takes the same correction: vs - vu, the deflection rate, is kept
    err_u = out.estimate[:, col_u] - (v - rate)
    assert np.sqrt(np.mean((err_u - hop)[after] ** 2)) < 1e-3
    np.testing.assert_allclose(out.estimate[:, col] - out.estimate[:, col_u], rate, atol=1e-12)


def test_heave_channel_corrects_the_body_heave_rate_from_all_four_corners() -> None:
    """Closed form: a rigid body whose filter estimate is wrong by a slow heave and a slow
    pitch at every corner; with the lever arms the heave rate loses the heave error (the
    least-squares heave part of the four corrections), the gyros' pitch rate is kept."""
    from fieldkit.checks.observe import HEAVE_SETTLE_S, heave_channel
    from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult

    fs = 200.0
    t = np.arange(int(40.0 * fs)) / fs
    levers = PLANT.sprayer.corner_lever_m
    heave = 0.03 * np.sin(2.0 * np.pi * 0.7 * t)
    pitch = 0.02 * np.sin(2.0 * np.pi * 1.1 * t)
    d_heave = 2.0 * np.pi * 0.7 * 0.03 * np.cos(2.0 * np.pi * 0.7 * t)
    d_pitch = 2.0 * np.pi * 1.1 * 0.02 * np.cos(2.0 * np.pi * 1.1 * t)
    wrong_h = 0.01 * np.sin(2.0 * np.pi * 0.2 * t)
    wrong_p = 0.004 * np.sin(2.0 * np.pi * 0.15 * t)
    est = np.zeros((t.size, len(OUTPUT_NAMES)))
    accs = np.zeros((t.size, 4))
    for i, (p, _r) in enumerate(levers):
        corner = heave + p * pitch
        est[:, OUTPUT_NAMES.index(f"vs_{('fl', 'fr', 'rl', 'rr')[i]}")] = (
            corner + wrong_h + p * wrong_p
        )
        accs[:, i] = d_heave + p * d_pitch
    col_h = OUTPUT_NAMES.index("heave_rate")
    est[:, col_h] = heave + wrong_h
    est[:, OUTPUT_NAMES.index("pitch_rate")] = pitch
    out, done = heave_channel(ObserverResult(t, est), accs - accs.mean(0), fs, levers)
    assert len(done) == 4
    after = t >= HEAVE_SETTLE_S
    assert np.sqrt(np.mean((out.estimate[:, col_h] - heave)[after] ** 2)) < 5e-4
    np.testing.assert_array_equal(
        out.estimate[:, OUTPUT_NAMES.index("pitch_rate")], est[:, OUTPUT_NAMES.index("pitch_rate")]
    )
    # without the lever arms the heave rate stays the filter's
    same, _ = heave_channel(ObserverResult(t, est), accs - accs.mean(0), fs)
    np.testing.assert_array_equal(same.estimate[:, col_h], est[:, col_h])
