"""Closed-loop replay over a reconstructed road (fieldkit.checks.closed_loop)."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.checks.closed_loop import closed_loop_replay
from fieldkit.checks.road_reconstruction import RoadReconstruction, reconstruct_road
from fieldkit.control.registry import get_controller
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.signals import BODY_SIGNALS, CORNERS
from fieldkit.plant.params import get_preset
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")
K = "afsa-bp-ts"


def through_filter(x: np.ndarray, road: RoadReconstruction) -> np.ndarray:
    """``x`` (mean removed) through the reconstruction's zero-phase gain H(f)."""
    f = np.fft.rfftfreq(x.size, 1.0 / road.fs_hz)
    gain = road.meta["settings"].response(f)
    return np.fft.irfft(np.fft.rfft(x - x.mean()) * gain, x.size)


@pytest.fixture(scope="module")
def runs() -> dict[str, Synthetic]:
    # same road seed: the two runs drive the same road, as a best-matched pair would
    return {
        "passive": synthetic_run(PLANT, None, duration_s=14.0, seed=4),
        K: synthetic_run(PLANT, get_controller(K, plant=PLANT), duration_s=14.0, seed=4, name=K),
    }


def test_true_road_reproduces_the_recorded_runs(runs: dict[str, Synthetic]) -> None:
    syn = runs["passive"]
    q = syn.truth[[f"q_{c}" for c in CORNERS]].to_numpy()
    t = syn.run.data["t"].to_numpy()
    true_road = RoadReconstruction(t, q, syn.run.data["speed"].to_numpy(), "section",
                                   (0.0, 100.0), syn.run.meta.run_id, {"edge_s": 0.0})  # fmt: skip
    out = closed_loop_replay(true_road, PLANT, ("passive", K), measured={k: v.run for k, v in
                             runs.items()}, ramp_s=2.0, settle_s=2.0)  # fmt: skip
    tab = out.table
    for s in BODY_SIGNALS:
        # the same plant on the same road (200 Hz samples, re-interpolated, and its own
        # start-up) against the recorded run: RMS within 6 %, noise in the measured
        # channels included (about 0.05 on the controlled roll's 0.17 rad/s^2 RMS: +4.5 %
        # in quadrature on its own)
        for name in ("passive", K):
            assert tab.loc[name, f"pred_rms_{s}"] == pytest.approx(
                tab.loc[name, f"meas_rms_{s}"], rel=0.06
            )
    assert (tab.loc["passive", [f"pred_improvement_{s}_pct" for s in BODY_SIGNALS]] == 0).all()


def test_reconstructed_road_predicts_the_measured_improvement(runs: dict[str, Synthetic]) -> None:
    road = reconstruct_road(runs["passive"].run, PLANT)
    out = closed_loop_replay(road, PLANT, ("passive", K), measured={k: v.run for k, v in
                             runs.items()})  # fmt: skip
    tab = out.to_pandas()
    assert tab.attrs["actuator"] == "valve"
    t = runs["passive"].run.data["t"].to_numpy()
    sel = (t >= out.window_s[0]) & (t <= out.window_s[1])
    for s in BODY_SIGNALS:
        # The road carries only what the reconstruction's filter H(f) passes, where the
        # controller gains most; the retuned controller improves by 25-45 %, so the raw
        # comparison is biased by a share of the improvement itself (predicted
        # 33.5/46.6/29.8 % against measured 30.6/42.4/25.1 %). The reference is the
        # measured improvement of the responses through that same H(f) (a near-linear
        # plant's response to the filtered road), compared as the RMS ratio
        # active/passive: measured 1.5/3.7/3.3 % apart. The floor is the 200 Hz road
        # itself: the true road at 200 Hz (test above) gives 1.8/3.1/2.2 %. At 5 %, lqr
        # (5.5/10/16 %) and skyhook (4.0/17/0.1 %) predictions would fail; bp-ts and
        # vu-ts ride within 1 % of afsa-bp-ts and cannot be told apart by ride metrics.
        ratio = {}
        for name in ("passive", K):
            x = through_filter(runs[name].run.channel(s).to_numpy(), road)
            ratio[name] = np.sqrt(np.mean(x[sel] ** 2))
        meas_ratio = ratio[K] / ratio["passive"]
        pred_ratio = 1.0 - float(tab.loc[K, f"pred_improvement_{s}_pct"]) / 100.0
        assert pred_ratio == pytest.approx(meas_ratio, rel=0.05)
        # the bias has the sign the argument gives: the raw prediction over-estimates
        pred = float(tab.loc[K, f"pred_improvement_{s}_pct"])
        assert pred > float(tab.loc[K, f"meas_improvement_{s}_pct"])
        # the road outside 0.4-10 Hz is missing, the rest is the same: RMS within 15 %
        assert tab.loc["passive", f"pred_rms_{s}"] == pytest.approx(
            tab.loc["passive", f"meas_rms_{s}"], rel=0.15
        )
    text = str(out)
    assert "actuator model: valve" in text
    assert K in text
    assert set(out.results) == {"passive", K}


def test_errors(runs: dict[str, Synthetic]) -> None:
    road = reconstruct_road(runs["passive"].run, PLANT)
    with pytest.raises(ParameterError, match="at least one controller"):
        closed_loop_replay(road, PLANT, ())
    short = RoadReconstruction(road.t_s[:800], road.q_m[:800], road.speed_mps[:800], "sensors",
                               road.band_hz, road.run_id, {"edge_s": 3.0})  # fmt: skip
    with pytest.raises(AnalysisError, match="too short"):
        closed_loop_replay(short, PLANT, ("passive",))
    assert np.isfinite(road.q_m).all()
