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
