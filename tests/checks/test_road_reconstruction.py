"""Road reconstruction (fieldkit.checks.road_reconstruction) against synthetic truth."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from fieldkit.checks.road_reconstruction import (
    RoadReconstructionSettings,
    reconstruct_road,
    road_from_section,
)
from fieldkit.control.registry import get_controller
from fieldkit.core.errors import AnalysisError, ParameterError
from fieldkit.core.run import Run, RunMeta
from fieldkit.core.signals import CORNERS
from fieldkit.plant.params import get_preset
from fieldkit.plant.road.section import RoadSection, drive_section
from tests.checks.replay_helpers import Synthetic, synthetic_run

PLANT = get_preset("paper")
Q = [f"q_{c}" for c in CORNERS]


@pytest.fixture(scope="module")
def passive() -> Synthetic:
    return synthetic_run(PLANT, None, duration_s=18.0, seed=3)


def test_pressure_path_matches_the_true_road(passive: Synthetic) -> None:
    rec = reconstruct_road(passive.run, PLANT)
    assert rec.meta["force"] == "pressure"
    assert rec.band_hz == (0.4, 10.0)
    cmp = rec.compare(passive.truth[Q].to_numpy())
    # measured on 18 s (the first 2 s the roughness fades in): 0.12-0.17 dB mean, <= 1.0 dB
    # worst bin, r >= 0.992 (1 mm deflection noise, 0.05 m/s^2 accelerometer noise); on
    # 16 s one bin of one wheel reached 2.0 dB
    assert (cmp["psd_mean_abs_db"] < 0.5).all()
    assert (cmp["psd_max_abs_db"] < 2.0).all()
    assert (cmp["correlation"] > 0.98).all()


def test_strut_model_path_second_implementation(passive: Synthetic) -> None:
    # the passive Eq. (1) strut on the measured deflection instead of the pressure
    strut = reconstruct_road(passive.run, PLANT, RoadReconstructionSettings(force="strut"))
    cmp = strut.compare(passive.truth[Q].to_numpy())
    assert (cmp["psd_mean_abs_db"] < 1.5).all()
    assert (cmp["correlation"] > 0.97).all()


def test_band_edge_is_where_the_noise_takes_over(passive: Synthetic) -> None:
    wide = reconstruct_road(passive.run, PLANT, RoadReconstructionSettings(lowpass_hz=60.0))
    cmp = wide.compare(passive.truth[Q].to_numpy())
    # 0.4-40 Hz: the deflection noise amplified by m_u d'' swamps the road above ~15 Hz
    assert (cmp["psd_max_abs_db"] > 6.0).all()


def test_active_run_without_pressure_is_refused() -> None:
    syn = synthetic_run(PLANT, get_controller("bp-ts", plant=PLANT), duration_s=2.0, seed=1,
                        name="bp-ts")  # fmt: skip
    run = Run(meta=syn.run.meta, data=syn.run.data.drop(columns=["pressure_fl"]))
    with pytest.raises(AnalysisError, match="without pressure sensors"):
        reconstruct_road(run, PLANT)
    with pytest.raises(ParameterError, match="lowpass_hz"):
        RoadReconstructionSettings(lowpass_hz=0.1)


def _speed_run(v: np.ndarray, fs: float) -> Run:
    t = np.arange(v.size) / fs
    meta = RunMeta("s/passive/00", "s", "passive", 0, float(v.mean()), 0)
    return Run(meta=meta, data=pd.DataFrame({"t": t, "speed": v}))


def test_section_method_samples_the_section_exactly() -> None:
    sec = RoadSection.generate("D", 120.0, 0.05, seed=4, track_m=PLANT.sprayer.track_m)
    fs = 200.0
    t = np.arange(round(10 * fs)) / fs
    v = 4.0 + 0.3 * np.sin(2 * np.pi * 0.1 * t)
    truth = drive_section(sec, v, 7.5, 0.12, fs, wheelbase_m=PLANT.sprayer.wheelbase_m)
    rec = road_from_section(_speed_run(v, fs), sec, 7.5, 0.12, plant=PLANT)
    np.testing.assert_allclose(rec.q_m, truth.q_m, atol=1e-12)
    off = road_from_section(_speed_run(v, fs), sec, 7.5, -0.3, plant=PLANT)
    assert not np.allclose(off.q_m, truth.q_m, atol=1e-4)
    with pytest.raises(AnalysisError, match="section is"):
        road_from_section(_speed_run(v, fs), sec, 100.0, 0.0, plant=PLANT)


def test_wheel_inputs_fade_in(passive: Synthetic) -> None:
    rec = reconstruct_road(passive.run, PLANT)
    inp = rec.to_wheel_inputs(ramp_s=2.0)
    np.testing.assert_array_equal(inp.q_m[0], 0.0)
    after = inp.t_s >= 2.0
    np.testing.assert_allclose(inp.q_m[after], rec.q_m[after], rtol=0, atol=1e-15)
    assert list(rec.to_pandas().columns) == ["t", *Q, "speed"]
