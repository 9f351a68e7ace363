"""One recording through ingest: round trip against the analytic truth, flags, failures."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from fieldkit.core.atomic import sha256_file
from fieldkit.core.signals import CORNERS
from fieldkit.ingest.derive import G_MPS2
from fieldkit.ingest.pipeline import IngestOptions, ingest_path, recording_to_run
from fieldkit.recording import ChannelMap, write_recording
from fieldkit.recording.mcap import write_mcap
from fieldkit.recording.model import MessageStream
from fieldkit.sensors import sensor_set
from fieldkit.store import RunStore
from tests.ingest.ingest_helpers import (
    CORNER,
    DEFL,
    HEAVE,
    PITCH,
    PRESS,
    ROLL,
    SPEED_MPS,
    START_NS,
    make_recording,
)

CAL = sensor_set("table5").calibration()
RIPPLE = 1e-3  # anti-aliasing pass-band ripple (timebase.antialias_taps, 60 dB design)


def _step(ch: str) -> float:
    return CAL[ch].step  # one DAQ quantisation step in SI units


FORMATS = {
    "mcap": "run.mcap",
    "rosbag1": "run.bag",
    "rosbag2": "run_bag2",
    "csv": "run.csv",
    "tdms": "run.tdms",
    "mdf4": "run.mf4",
}


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_round_trip_matches_truth_within_quantisation(fmt: str, tmp_path: Path) -> None:
    """Every format: written by fieldkit's writer, ingested, compared with the truth."""
    path = write_recording(make_recording(6.0), tmp_path / FORMATS[fmt], format=fmt)
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store)
    assert report.status == "ok", report.error
    run = store.get(report.run_id)
    assert run.meta.extra["source_format"] == fmt
    d = run.data
    t = d["t"].to_numpy()
    assert run.fs_hz == pytest.approx(200.0)
    inner = slice(20, -20)  # away from the ends of the resampling and derivative filters
    # IMU: float64 in the file, no resampling at 200 Hz -> exact up to round-off
    np.testing.assert_allclose(d["body_acc"], HEAVE(t), atol=1e-9)
    np.testing.assert_allclose(d["pitch"], PITCH(t), atol=1e-12)
    np.testing.assert_allclose(d["roll"], ROLL(t), atol=1e-12)
    np.testing.assert_allclose(d["pitch_rate"], PITCH(t, 1), atol=1e-12)
    np.testing.assert_allclose(d["roll_rate"], ROLL(t, 1), atol=1e-12)
    # angular acceleration: the differentiator's gain error below 2 Hz is < 1e-4
    amp = PITCH.amp * (2 * np.pi * PITCH.f_hz) ** 2
    np.testing.assert_allclose(d["pitch_acc"][inner], PITCH(t, 2)[inner], atol=2e-4 * amp)
    # DAQ: 16-bit quantisation + pass-band ripple of the 1 kHz -> 200 Hz decimation
    for c in CORNERS:
        a = CORNER[c]
        np.testing.assert_allclose(
            d[f"corner_acc_{c}"][inner], a(t)[inner], atol=_step(f"acc_{c}") + RIPPLE * a.amp
        )
        x = DEFL[c]
        np.testing.assert_allclose(
            d[f"defl_{c}"][inner], x(t)[inner], atol=_step(f"disp_{c}") + RIPPLE * x.amp
        )
        v_amp = x.amp * 2 * np.pi * x.f_hz
        # velocity: quantisation noise through the differentiator stays < 1 % of amplitude
        np.testing.assert_allclose(d[f"defl_vel_{c}"][inner], x(t, 1)[inner], atol=0.01 * v_amp)
        p = PRESS[c]
        np.testing.assert_allclose(
            d[f"pressure_{c}"][inner], p(t)[inner], atol=_step(f"press_{c}") + RIPPLE * p.amp
        )
    np.testing.assert_allclose(d["speed"], SPEED_MPS, atol=1e-12)
    np.testing.assert_allclose(d["distance"], SPEED_MPS * t, atol=1e-9)
    assert run.units["pitch_acc"] == "rad/s^2"
    assert run.units["stroke_fl"] == "m"
    assert run.usable
    assert run.meta.campaign == "test"
    assert run.meta.extra["timing"]["/daq/analog"]["rate_hz"] == pytest.approx(1000.0)


def test_source_is_never_touched(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_mcap(make_recording(3.0), path)
    os.chmod(path, 0o444)  # read-only: ingest must not need to write it
    before = (sha256_file(path), path.stat().st_mtime_ns, path.stat().st_size)
    store = RunStore(tmp_path / "store")
    assert ingest_path(path, store).status == "ok"
    assert ingest_path(path, store, options=IngestOptions(force=True)).status == "ok"
    assert (sha256_file(path), path.stat().st_mtime_ns, path.stat().st_size) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap", "store"]


def test_reingest_is_idempotent_and_skips_unchanged(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    write_mcap(make_recording(3.0), path)
    store = RunStore(tmp_path / "store")
    first = ingest_path(path, store)
    row = store.catalog.row(first.run_id)
    assert row is not None
    parquet = store.root / row.data_path
    mtime = parquet.stat().st_mtime_ns
    again = ingest_path(path, store)
    assert again.status == "skipped"
    assert again.run_id == first.run_id
    assert parquet.stat().st_mtime_ns == mtime  # nothing rewritten
    assert store.catalog.row(first.run_id) == row
    # new bytes for the same run: ingested again, replacing the run
    write_mcap(make_recording(4.0), path)
    assert ingest_path(path, store).status == "ok"
    assert len(store.runs()) == 1
    assert store.get(first.run_id).data["t"].iloc[-1] > 3.5
    assert store.verify().complete


def test_unsynchronised_imu_clock_is_corrected_and_flagged() -> None:
    rec = make_recording(4.0, imu_clock_offset_ns=2_000_000_000)  # IMU stamps 2 s early
    run = recording_to_run(rec)
    [flag] = [q for q in run.quality if q.code == "clock"]
    assert "/daq/analog" in flag.message
    assert "+2.0000 s" in flag.message or "-2.0000 s" in flag.message
    t = run.data["t"].to_numpy()
    # after correction the DAQ and the IMU agree again (tilt removal uses the IMU angles)
    inner = slice(20, -20)
    a = CORNER["fl"]
    np.testing.assert_allclose(
        run.data["corner_acc_fl"][inner], a(t)[inner], atol=_step("acc_fl") + RIPPLE * a.amp
    )


def test_dropout_duplicates_and_backward_stamps_are_flagged_with_topic() -> None:
    rec = make_recording(5.0)
    imu = rec.messages("/imu")
    keep = np.ones(len(imu), bool)
    keep[400:460] = False  # 0.3 s dropout at t = 2 s
    idx = np.flatnonzero(keep)
    idx = np.insert(idx, 100, idx[99])  # one duplicate message
    idx[200], idx[201] = idx[201], idx[200]  # two messages logged out of order
    rec.streams["/imu"] = MessageStream(
        "/imu",
        imu.msgtype,
        imu.log_time_ns[idx],
        imu.stamp_ns[idx],
        {k: v[idx] for k, v in imu.fields.items()},
    )
    run = recording_to_run(rec)
    codes = {q.code: q for q in run.quality}
    assert codes["dropout"].channel == "/imu"
    assert codes["dropout"].severity == "error"  # 0.3 s > dropout_error_s
    assert "0.300 s at t=1.995 s" in codes["dropout"].message
    assert "1 duplicate stamps" in codes["duplicate_stamps"].message
    assert codes["non_monotonic"].channel == "/imu"
    assert not run.usable
    # the cleaned stream still gives the truth outside the gap
    t = run.data["t"].to_numpy()
    ok = (t < 1.9) & (t > 0.1)
    np.testing.assert_allclose(run.data["body_acc"][ok], HEAVE(t[ok]), atol=1e-9)


def test_speed_band_and_saturation_flags() -> None:
    run = recording_to_run(make_recording(3.0, speed_mps=SPEED_MPS * 1.25))
    [sp] = [q for q in run.quality if q.code == "speed_band"]
    assert sp.severity == "error"
    assert "+25.0% off the target" in sp.message
    # strut accelerations beyond +-5 g clip at the end of the 1-5 V span
    run = recording_to_run(make_recording(3.0, corner_scale=30.0))
    sat = [q for q in run.quality if q.code == "saturation"]
    assert {q.channel for q in sat} == {f"acc_{c}" for c in CORNERS}
    assert all(q.severity == "error" for q in sat)
    # the clipped reading never exceeds the rated range
    assert run.data["corner_acc_fl"].max() <= 5 * G_MPS2 + 1e-6


def test_missing_imu_fails_naming_file_and_topic(tmp_path: Path) -> None:
    rec = make_recording(3.0)
    del rec.streams["/imu"]
    path = tmp_path / "noimu.mcap"
    write_mcap(rec, path)
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store)
    assert report.status == "failed"
    assert str(path) in report.error
    assert "'/imu' is missing" in report.error
    [row] = store.failures()
    assert row.error == report.error
    assert store.runs() == []


def test_foreign_recording_through_a_channel_map(tmp_path: Path) -> None:
    """An IMU mounted upside down and turned 90 deg, on another topic, with unusable header
    stamps: the channel map (log time base) brings it back to the truth."""
    from fieldkit.recording.channelmap import ImuMount, matrix_from_rpy, quat_from_matrix
    from fieldkit.sensors.imu import quat_multiply

    rec = make_recording(4.0)
    imu = rec.messages("/imu")
    r_bi = matrix_from_rpy(np.pi, 0.0, np.pi / 2)  # R_body_imu
    q_bi = quat_from_matrix(r_bi)
    foreign = MessageStream(
        "/sensors/imu/data",
        imu.msgtype,
        imu.log_time_ns,
        np.zeros_like(imu.stamp_ns),  # a device that never set its stamps
        {
            "orientation": quat_multiply(imu["orientation"], q_bi[None, :]),
            "angular_velocity": imu["angular_velocity"] @ r_bi,  # R^T v for each row
            "linear_acceleration": imu["linear_acceleration"] @ r_bi,
        },
    )
    del rec.streams["/imu"]
    rec.streams[foreign.topic] = foreign
    path = write_recording(rec, tmp_path / "foreign.mcap")
    cmap = ChannelMap(
        imu_topic="/sensors/imu/data",
        mount=ImuMount(tuple(tuple(float(v) for v in row) for row in r_bi)),
        time_base="log",
    )
    store = RunStore(tmp_path / "store")
    report = ingest_path(path, store, cmap)
    assert report.status == "ok", report.error
    run = store.get(report.run_id)
    d = run.data
    # on the log clock the IMU's samples are 1 ms late and the run starts once the DAQ has
    # logged its first block: the truth's time of each row follows from the run's start
    t = d["t"].to_numpy() + (run.meta.start_time_ns - START_NS - 1_000_000) * 1e-9
    assert run.meta.extra["time_base"] == "log"
    np.testing.assert_allclose(d["body_acc"], HEAVE(t), atol=1e-9)
    np.testing.assert_allclose(d["pitch"], PITCH(t), atol=1e-9)
    np.testing.assert_allclose(d["roll_rate"], ROLL(t, 1), atol=1e-9)
