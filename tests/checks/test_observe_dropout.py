"""A recorded run whose DAQ stream dropped out (fieldkit.checks.observe): the bridge ingest
drew is located, the nonlinear observer predicts across it with the choice stated, and it
tracks the wheels better than the linear fallback and than taking the bridge as readings."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fieldkit.checks.observe import (
    DROPOUT_GUARD_S,
    HEAVE_SETTLE_S,
    choose_observer,
    dropout_bridge,
    heave_channel,
    observe_run,
    observe_run_nonlinear,
    recorded_tuning,
)
from fieldkit.control.observer import KalmanTuning
from fieldkit.control.observer_result import OUTPUT_NAMES, ObserverResult
from fieldkit.core.run import QualityFlag, Run
from fieldkit.core.signals import CORNERS
from fieldkit.plant.params import get_preset
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")
GAP = (14.0, 15.0)
"""The DAQ's last sample before the dropout and its first after it [s]."""
DAQ_PREFIXES = ("corner_acc_", "defl_", "defl_vel_", "pressure_")
"""Run channels of the DAQ's strut sensors (the ones a dropout of its stream takes)."""


def _dropout(run: Run, *, stated: bool = True) -> tuple[Run, np.ndarray]:
    """``run`` with its DAQ channels bridged linearly over :data:`GAP`, as ingest bridges a
    dropout, and flagged; with ``stated`` the run's timing states the missing time."""
    t = run.data["t"].to_numpy()
    a, b = (int(np.searchsorted(t, g)) for g in GAP)
    inside = np.zeros(t.size, dtype=bool)
    inside[a + 1 : b] = True
    data = run.data.copy()
    for col in data.columns:
        if col.startswith(DAQ_PREFIXES):
            x = data[col].to_numpy(dtype=np.float64).copy()
            x[inside] = np.interp(t[inside], t[[a, b]], x[[a, b]])
            data[col] = x
    missing_s = (b - a - 1) / run.fs_hz
    extra = dict(run.meta.extra)
    if stated:
        extra["timing"] = {"/daq/analog": {"rate_hz": 1000.0, "gap_total_s": missing_s}}
    flag = QualityFlag(
        "dropout",
        "/daq/analog",
        f"[/daq/analog]: 1 gaps, {missing_s:.3f} s missing; bridged by linear interpolation",
        "error",
    )
    meta = replace(run.meta, extra=extra)
    return Run(meta=meta, data=data, units=dict(run.units), quality=[flag]), inside


@pytest.fixture(scope="module")
def synth() -> Synthetic:
    return synthetic_run(PLANT, None, duration_s=30.0, seed=4)


def test_the_bridge_is_located(synth: Synthetic) -> None:
    run, inside = _dropout(synth.run)
    bridge = dropout_bridge(run)
    assert bridge is not None
    np.testing.assert_array_equal(bridge.missing, inside)  # stated = located: no widening
    assert bridge.stated_s == pytest.approx(inside.sum() / run.fs_hz)
    # without the stated time: widened by the guard on each side
    run2, _ = _dropout(synth.run, stated=False)
    guarded = dropout_bridge(run2)
    assert guarded is not None
    pad = round(DROPOUT_GUARD_S * run.fs_hz)
    assert guarded.missing.sum() == inside.sum() + 2 * pad
    assert guarded.missing[inside].all()
    # no flag, a flag on one raw channel, or a stated time the line outlasts: no bridge
    assert dropout_bridge(synth.run) is None
    dead = QualityFlag("dropout", "disp_fl", "dead sensor", "error")
    one = Run(meta=run.meta, data=run.data, quality=[dead])
    assert dropout_bridge(one) is None
    short = replace(run.meta, extra={"timing": {"/daq/analog": {"gap_total_s": 0.1}}})
    assert dropout_bridge(Run(meta=short, data=run.data, quality=run.quality)) is None


def test_the_nonlinear_observer_bridges_the_dropout(synth: Synthetic) -> None:
    run, inside = _dropout(synth.run)
    kind, groups, why = choose_observer(run)
    assert (kind, groups) == ("nonlinear", ("corner_acc", "gyro", "defl", "pressure"))
    assert why == "all strut sensors, bridging 1.0 s of dropout"
    res = observe_run(run, PLANT, truth=synth.truth, observer="auto")
    assert res.meta["observer"] == "nonlinear (all strut sensors, bridging 1.0 s of dropout)"
    assert res.meta["missing_s"] == pytest.approx(inside.sum() / run.fs_hz)
    assert res.meta["heave_channel"] == list(CORNERS)  # both stretches fused on their own
    t0 = float(res.t_s[0]) + 1.0
    er = res.er_report(t0)["er_pct"].to_dict()
    # the bridge taken as readings (the recorded tuning, no mask) and the linear filter on
    # what the flags leave it (the gyros): the choice before the bridge was located
    asis = observe_run_nonlinear(run, PLANT, recorded_tuning(run, PLANT), truth=synth.truth)
    er_asis = asis.er_report(t0)["er_pct"].to_dict()
    gyro = observe_run(run, PLANT, KalmanTuning(sensors=("gyro",)), truth=synth.truth)
    er_gyro = gyro.er_report(t0)["er_pct"].to_dict()
    for q in ("sprung velocity", "unsprung velocity"):
        assert er[q] > er_asis[q] + 5.0
        assert er[q] > er_gyro[q] + 20.0
    assert er["unsprung velocity"] > 75.0


def test_heave_channel_fuses_each_stretch_between_gaps() -> None:
    """Closed form: the filter wrong by a 0.2 Hz heave, a reading missing for 1 s: each
    stretch either side is corrected on its own, the gap keeps the filter's estimate."""
    fs = 200.0
    t = np.arange(int(40.0 * fs)) / fs
    w = 2.0 * np.pi * np.array([0.15, 0.4, 1.3])
    amp = np.array([0.02, 0.03, 0.05])
    v = (amp[:, None] * np.sin(w[:, None] * t)).sum(0)
    acc = (amp[:, None] * w[:, None] * np.cos(w[:, None] * t)).sum(0)
    acc -= acc.mean()
    wrong = 0.01 * np.sin(2.0 * np.pi * 0.2 * t)
    est = np.zeros((t.size, len(OUTPUT_NAMES)))
    col = OUTPUT_NAMES.index("vs_fl")
    est[:, col] = v + wrong
    gap = (t >= 19.0) & (t < 20.0)
    accs = np.zeros((t.size, 4))
    accs[:, 0] = np.where(gap, np.nan, acc)
    out, done = heave_channel(ObserverResult(t, est), accs, fs)
    assert done[0] == "fl"
    np.testing.assert_array_equal(out.estimate[gap, col], est[gap, col])
    err = out.estimate[:, col] - v
    settled = ~gap & ((t >= HEAVE_SETTLE_S) & (t < 19.0) | (t >= 20.0 + HEAVE_SETTLE_S))
    # the stretches' ends (the zero-phase low-pass at a cut) leave ~0.4 mm/s of the 7 mm/s
    assert np.sqrt(np.mean(err[settled] ** 2)) < 2e-3
    assert np.sqrt(np.mean(wrong[settled] ** 2)) > 5e-3
