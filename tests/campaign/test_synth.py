"""The synthetic campaign: determinism, the planned bad runs, speed band, truth and ingest."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from fieldkit.campaign.plan import CampaignPlan, FaultPlan, default_plan
from fieldkit.campaign.runs import plan_runs
from fieldkit.campaign.simulate import simulate_campaign
from fieldkit.campaign.synth import CampaignSummary
from fieldkit.recording import open_recording

SEED = 5


def small_plan() -> CampaignPlan:
    """The default plan's sprayer and section, 2 runs x 2 controllers x 6 s, three faults."""
    p = default_plan()
    return dataclasses.replace(
        p,
        runs=dataclasses.replace(
            p.runs, controllers=("passive", "bp-ts"), runs_per_controller=2, duration_s=6.0,
            lead_in_s=2.0, rest_s=10.0, return_s=10.0, controller_change_s=60.0,
        ),
        faults=(
            FaultPlan("passive", 0, "dropout", start_s=2.0, duration_s=0.5),
            FaultPlan("passive", 1, "truncated", at_fraction=0.5),
            FaultPlan("bp-ts", 1, "wrong_speed", speed_kmh=12.0),
        ),
    )  # fmt: skip


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> CampaignSummary:
    return simulate_campaign(small_plan(), tmp_path_factory.mktemp("c1"), SEED, workers=1)


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.mark.slow
def test_same_seed_same_bytes_in_a_process_pool(campaign: CampaignSummary, tmp_path: Path) -> None:
    again = simulate_campaign(small_plan(), tmp_path, SEED, workers=2)
    a, b = _files(campaign.out_dir), _files(again.out_dir)
    assert sorted(a) == [
        "bp-ts-00.mcap", "bp-ts-01.mcap", "campaign.toml", "manifest.json",
        "passive-00.mcap", "passive-01.mcap", "truth/bp-ts-00.parquet",
        "truth/bp-ts-01.parquet", "truth/field_vehicle.json", "truth/passive-00.parquet",
        "truth/passive-01.parquet",
    ]  # fmt: skip
    assert sorted(b) == sorted(a)
    for name in a:
        assert a[name] == b[name], f"{name} differs between two runs with the same seed"


def test_another_seed_changes_the_runs_not_the_section(tmp_path: Path) -> None:
    plan = small_plan().with_runs(1)
    one = plan_runs(plan.with_seed(1))
    two = plan_runs(plan.with_seed(2))
    assert [s.start_offset_m for s in one] != [s.start_offset_m for s in two]
    # a run's draws do not depend on how many runs are simulated
    assert plan_runs(plan.with_seed(1))[0] == plan_runs(small_plan().with_seed(1))[0]


def test_campaign_toml_and_manifest(campaign: CampaignSummary) -> None:
    out = campaign.out_dir
    again = CampaignSummary.from_dir(out)
    assert again.plan == campaign.plan
    assert again.plan.campaign.seed == SEED
    manifest = json.loads((out / "manifest.json").read_text())
    assert [e["run_id"] for e in manifest["runs"]] == [
        "paper-field/passive/00", "paper-field/passive/01",
        "paper-field/bp-ts/00", "paper-field/bp-ts/01",
    ]  # fmt: skip
    # oil warms over the campaign; rest cools it only partly
    oil = [e["oil_start_degc"] for e in manifest["runs"]]
    assert oil == sorted(oil)
    frame = campaign.to_pandas()
    assert list(frame["faults"]) == ["dropout", "truncated", "", "wrong_speed"]


def test_recording_carries_run_metadata_and_every_topic(campaign: CampaignSummary) -> None:
    rec = open_recording(campaign.out_dir / "bp-ts-00.mcap")
    md = rec.metadata
    assert md["run_id"] == "paper-field/bp-ts/00"
    assert md["controller"] == "bp-ts"
    assert md["target_speed_mps"] == pytest.approx(15 / 3.6)
    assert md["synthetic"] is True
    assert md["actuator"] == "valve"
    assert rec.calibration is not None
    assert set(rec.streams) == {
        "/daq/analog", "/imu", "/imu/mag", "/control/command", "/control/state",
        "/vehicle/speed", "/gnss/fix", "/hydraulics/oil_temperature",
    }  # fmt: skip
    assert len(rec.analog()) == 6000  # 6 s at 1 kHz
    assert rec.truncated_at is None
    assert rec.problems == []


def test_dropout_is_where_it_was_planned(campaign: CampaignSummary) -> None:
    entry = campaign.runs[0]
    (fault,) = entry["faults"]
    rec = open_recording(campaign.out_dir / entry["file"])
    stamps = rec.analog().stamp_ns
    gaps = np.diff(stamps)
    big = np.flatnonzero(gaps > 1_500_000)
    assert big.size == 1
    t_gap = (stamps[big[0]] - entry["start_time_ns"]) * 1e-9
    lost = gaps[big[0]] * 1e-9 - 1e-3
    assert t_gap == pytest.approx(2.0, abs=0.011)  # block edges: 10 ms
    assert lost == pytest.approx(0.5, abs=0.011)
    assert fault["samples_removed"] == len(np.arange(6000)) - len(stamps)


def test_truncated_file_is_cut_inside_a_chunk(campaign: CampaignSummary) -> None:
    entry = campaign.runs[1]
    (fault,) = entry["faults"]
    path = campaign.out_dir / entry["file"]
    assert path.stat().st_size == fault["size_after_bytes"] < fault["size_before_bytes"]
    assert (
        fault["chunk_start_offset"]
        < fault["size_after_bytes"]
        < fault["chunk_start_offset"] + fault["chunk_length"]
    )
    rec = open_recording(path)
    assert rec.truncated_at is not None
    assert "inside a chunk" in rec.truncated_at.what
    # the readable part ends before the run's end
    assert rec.analog().stamp_ns[-1] < entry["start_time_ns"] + 6_000_000_000 - 10_000_000


def test_speed_band_and_wrong_speed(campaign: CampaignSummary) -> None:
    target = 15 / 3.6
    for entry in campaign.runs:
        truth = pd.read_parquet(campaign.out_dir / entry["truth_file"])
        rec = open_recording(campaign.out_dir / entry["file"])
        speed = rec.messages("/vehicle/speed")
        logged = speed["linear"][:, 0]
        # the logged speed is the truth plus 0.02 m/s sensor noise (also in a truncated file)
        t_log = (speed.stamp_ns - entry["start_time_ns"]) * 1e-9
        true_at = np.interp(t_log, truth["t"], truth["speed"])
        assert np.std(logged - true_at) == pytest.approx(0.02, rel=0.35)
        assert abs(np.mean(logged - true_at)) < 0.01
        if any(f["kind"] == "wrong_speed" for f in entry["faults"]):
            assert truth["speed"].mean() == pytest.approx(12 / 3.6, rel=0.03)
            assert abs(logged.mean() / target - 1) > 0.1
        else:
            assert truth["speed"].min() >= target * 0.9
            assert truth["speed"].max() <= target * 1.1
            assert abs(entry["speed_mean_mps"] / target - 1) <= 0.05  # mean within half band


def test_truth_parquet_matches_the_manifest_rms(campaign: CampaignSummary) -> None:
    for entry in campaign.runs:
        truth = pd.read_parquet(campaign.out_dir / entry["truth_file"])
        assert truth["t"].iloc[1] == pytest.approx(1 / 200)
        rms = np.sqrt(np.mean(truth["body_acc"].to_numpy(np.float64) ** 2))
        # 200 Hz subsample of the 1 kHz signal: unbiased, sampling scatter ~2 % over 6 s
        assert rms == pytest.approx(entry["rms_body_acc_mps2"], rel=0.05)


def test_ingest_recovers_the_true_body_rms(campaign: CampaignSummary) -> None:
    """The recording, through the sensor models and the ingest, gives the truth back."""
    from fieldkit.ingest.pipeline import recording_to_run

    entry = campaign.runs[2]  # bp-ts-00, fault-free
    run = recording_to_run(open_recording(campaign.out_dir / entry["file"]))
    truth = pd.read_parquet(campaign.out_dir / entry["truth_file"])
    ingested = float(np.sqrt(np.mean(run.data["body_acc"].to_numpy() ** 2)))
    true = float(np.sqrt(np.mean(truth["body_acc"].to_numpy(np.float64) ** 2)))
    # IMU accelerometer noise and bias, gravity and tilt removal: ~1 % on the RMS (the
    # angular accelerations come from differentiated gyro rates, the ingest's own matter)
    assert ingested == pytest.approx(true, rel=0.03)
    assert not [q for q in run.quality if q.code in ("dropout", "speed_band", "truncated")]


def test_sensor_readings_become_the_daq_and_imu_streams() -> None:
    from fieldkit.campaign.daq import sensor_streams
    from fieldkit.recording import schemas
    from fieldkit.recording.model import AnalogStream, MessageStream
    from fieldkit.sensors import ANALOG_CHANNELS, SensorTruth, sensor_set

    n = 2000
    z = np.zeros(n)
    truth = SensorTruth(
        1000.0, z, z, z, z, z, np.zeros((n, 4)), np.zeros((n, 4)), np.full((n, 4), 8e6)
    )
    readings = sensor_set("table5").simulate(truth, seed=3, t0_ns=10**18)
    streams = sensor_streams(readings)
    assert list(streams) == ["/daq/analog", "/imu", "/imu/mag"]
    analog, imu, mag = streams["/daq/analog"], streams["/imu"], streams["/imu/mag"]
    assert isinstance(analog, AnalogStream)
    assert isinstance(imu, MessageStream)
    assert isinstance(mag, MessageStream)
    assert analog.channels == ANALOG_CHANNELS
    assert analog.volts is readings.volts
    np.testing.assert_array_equal(analog.block_starts, np.arange(0, n, 10))
    assert analog.rate_hz == pytest.approx(1000.0)
    assert (imu.msgtype, mag.msgtype) == (schemas.IMU, schemas.MAGNETIC_FIELD)
    assert imu.rate_hz == pytest.approx(200.0)
    assert imu["orientation"] is readings.imu.orientation
    np.testing.assert_array_equal(mag.stamp_ns, imu.stamp_ns)
    assert mag.stamp_ns is not imu.stamp_ns  # each stream owns its time arrays
