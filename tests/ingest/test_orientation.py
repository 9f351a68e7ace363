"""Orientation of a raw IMU against ground truth: a simulated 50 s campaign run with its
quaternions zeroed (cold start, the sensor model's gyro and accelerometer biases), a start
from rest with a sustained acceleration, closed forms (static tilt, constant rate), the
ingest integration and flags, and the real AR.Drone recording against its own fusion."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fieldkit.campaign.plan import default_plan
from fieldkit.campaign.runs import plan_runs, simulate_run
from fieldkit.campaign.synth import build_recording, truth_frame
from fieldkit.core.errors import IngestError, RecordingError
from fieldkit.core.run import Run
from fieldkit.ingest.derive import pitch_roll
from fieldkit.ingest.orientation import (
    estimate_orientation,
    imu_motion_flags,
    magnetometer_on_stamps,
)
from fieldkit.ingest.pipeline import recording_to_run
from fieldkit.recording import open_recording
from fieldkit.recording.channelmap import ChannelMap
from fieldkit.recording.model import Recording
from fieldkit.sensors import SensorTruth, sensor_set
from fieldkit.sensors.analog import G_MPS2
from fieldkit.sensors.imu import quat_from_rpy, rotate_to_body
from tests.ingest.ingest_helpers import make_recording

REAL = Path(__file__).resolve().parents[2] / ".." / "shared" / "real"
ARDRONE = REAL / "ardrone_imu.bag"
BOUND_DEG = 0.5


def _rms_deg(x: np.ndarray) -> float:
    return float(np.degrees(np.sqrt(np.mean(np.square(x)))))


def _zero_quaternions(rec: Recording) -> Recording:
    imu = rec.messages("/imu")
    fields = dict(imu.fields, orientation=np.zeros((len(imu), 4)))
    streams = dict(rec.streams)
    streams["/imu"] = replace(imu, fields=fields)
    return replace(rec, streams=streams)


@pytest.fixture(scope="module")
def campaign_run() -> tuple[Run, np.ndarray, np.ndarray, dict[str, list[float]]]:
    """A full 50 s run of the default campaign, ingested with its quaternions zeroed."""
    plan = default_plan()
    assert plan.runs.duration_s == 50.0
    spec = plan_runs(plan)[0]
    sim = simulate_run(plan, spec)
    rec, info = build_recording(plan, sim)
    run = recording_to_run(_zero_quaternions(rec))
    truth = truth_frame(sim, every=5)  # 200 Hz, from the first IMU sample
    m = min(len(truth), len(run.data))
    pitch = truth["pitch"].to_numpy(np.float64)[:m]
    roll = truth["roll"].to_numpy(np.float64)[:m]
    return run, pitch, roll, info["imu_bias"]


def test_campaign_run_from_cold_start_within_half_a_degree(
    campaign_run: tuple[Run, np.ndarray, np.ndarray, dict[str, list[float]]],
) -> None:
    run, pitch, roll, bias = campaign_run
    m = pitch.size
    assert m >= 0.99 * 50 * 200
    e_pitch = run.data["pitch"].to_numpy()[:m] - pitch
    e_roll = run.data["roll"].to_numpy()[:m] - roll
    figures = (
        f"RMS over the full {m / 200:.1f} s: roll {_rms_deg(e_roll):.3f} deg, pitch "
        f"{_rms_deg(e_pitch):.3f} deg; first 3 s: roll {_rms_deg(e_roll[:600]):.3f}, pitch "
        f"{_rms_deg(e_pitch[:600]):.3f} deg (true roll/pitch std "
        f"{np.degrees(roll.std()):.3f}/{np.degrees(pitch.std()):.3f} deg)"
    )
    assert _rms_deg(e_roll) < BOUND_DEG, figures
    assert _rms_deg(e_pitch) < BOUND_DEG, figures
    assert _rms_deg(e_roll[:600]) < 2 * BOUND_DEG, figures  # the cold start itself
    assert _rms_deg(e_pitch[:600]) < 2 * BOUND_DEG, figures
    # the estimate follows the motion, not just the mean: error well below the signal, on
    # the axis the section moves most (the corrugation's pitch null leaves pitch small)
    err, motion = max(((e_pitch, pitch), (e_roll, roll)), key=lambda pair: np.std(pair[1]))
    assert np.std(err) < 0.7 * np.std(motion), figures
    print(figures)
    # the sensor model's gyro has a bias (0.1 deg/s class), and the estimate removes it
    true_bias = np.asarray(bias["gyro"])
    assert np.max(np.abs(true_bias[:2])) > np.radians(0.02)
    md = run.meta.extra["orientation"]
    assert md["source"] == "estimated"
    assert md["library"].startswith("imufusion ")
    assert md["settings"]["acceleration_rejection_deg"] == 3.0
    assert "zero or not unit" in md["reason"]
    est_bias = np.asarray(md["gyro_bias_rps"])
    np.testing.assert_allclose(est_bias[:2], true_bias[:2], atol=0.3 * np.abs(true_bias[:2]).max())
    assert md["magnetometer_samples"] > 0


def _analytic_truth(seconds: float = 30.0) -> tuple[SensorTruth, np.ndarray, np.ndarray]:
    """At rest on a slope for 5 s, then pulling away at 0.8 m/s^2 for 5 s while pitching and
    rolling, cruising, braking at 1 m/s^2 from 24 s: (truth at 1 kHz, pitch, roll) [rad]."""
    fs = 1000.0
    n = round(seconds * fs)
    t = np.arange(n) / fs
    box = np.ones(200) / 200
    fwd = np.convolve(
        np.where((t >= 5) & (t < 10), 0.8, 0.0) - np.where((t >= 24) & (t < 26), 1.0, 0.0),
        box,
        mode="same",
    )
    moving = t >= 5
    pitch = np.radians(-2.0) + np.radians(1.5) * np.sin(2 * np.pi * 0.8 * t) * moving
    roll = np.radians(3.0) + np.radians(2.0) * np.sin(2 * np.pi * 0.5 * t + 1) * moving
    z4 = np.zeros((n, 4))
    truth = SensorTruth(
        fs_hz=fs,
        body_acc=1.5 * np.sin(2 * np.pi * 2.1 * t) * moving,
        pitch=pitch,
        roll=roll,
        pitch_rate=np.gradient(pitch) * fs,
        roll_rate=np.gradient(roll) * fs,
        corner_acc=z4,
        defl=z4,
        pressure=z4 + 8e6,
        heading_rad=0.3,
        forward_acc=fwd,
    )
    return truth, pitch, roll


def test_start_from_rest_and_sustained_acceleration() -> None:
    truth, pitch, roll = _analytic_truth()
    r = sensor_set().simulate(truth, seed=4)
    imu = r.imu
    est = estimate_orientation(
        r.imu_stamp_ns, imu.linear_acceleration, imu.angular_velocity, imu.magnetic_field
    )
    p, q = pitch_roll(est.q_xyzw)
    e_p, e_r = p - pitch[imu.index], q - roll[imu.index]
    # the accelerometer alone tilts by a/g during the pull-away: what rejection must avoid
    acc = imu.linear_acceleration
    acc_pitch = np.arctan2(-acc[:, 0], np.hypot(acc[:, 1], acc[:, 2]))
    naive = _rms_deg(acc_pitch - pitch[imu.index])
    figures = (
        f"roll {_rms_deg(e_r):.3f}, pitch {_rms_deg(e_p):.3f} deg RMS (accelerometer alone: "
        f"pitch {naive:.2f} deg); at rest, first 5 s: roll {_rms_deg(e_r[:1000]):.3f}, "
        f"pitch {_rms_deg(e_p[:1000]):.3f} deg"
    )
    assert _rms_deg(e_r) < BOUND_DEG, figures
    assert _rms_deg(e_p) < BOUND_DEG, figures
    assert _rms_deg(e_r[:1000]) < BOUND_DEG, figures
    assert _rms_deg(e_p[:1000]) < BOUND_DEG, figures
    assert naive > 2 * BOUND_DEG, figures
    print(figures)


def test_static_tilt_is_gravity_exactly() -> None:
    roll, pitch = np.radians(12.0), np.radians(-7.0)
    n = 400
    q = quat_from_rpy(np.full(n, roll), np.full(n, pitch), np.zeros(n))
    f_body = rotate_to_body(q, np.array([[0.0, 0.0, G_MPS2]]))
    t = np.arange(n, dtype=np.int64) * 5_000_000
    est = estimate_orientation(t, f_body, np.zeros((n, 3)))
    p, r = pitch_roll(est.q_xyzw)
    # closed form: roll = atan2(fy, fz), pitch = atan2(-fx, hypot(fy, fz)) (float32 inside)
    fx, fy, fz = f_body[-1]
    assert r[-1] == pytest.approx(np.arctan2(fy, fz), abs=1e-5)
    assert p[-1] == pytest.approx(np.arctan2(-fx, np.hypot(fy, fz)), abs=1e-5)
    assert np.all(np.abs(r[1:] - roll) < 1e-4)  # from the first step: initialised on gravity
    np.testing.assert_allclose(est.gyro_bias_rps, 0.0, atol=1e-6)


def test_constant_rate_integrates_to_rate_times_time() -> None:
    # roll at a constant 20 deg/s, the specific force turning with it: roll(t) = w t
    rate, fs, n = np.radians(20.0), 200.0, 800
    t_s = np.arange(n) / fs
    roll = rate * t_s
    q = quat_from_rpy(roll, np.zeros(n), np.zeros(n))
    f_body = rotate_to_body(q, np.array([[0.0, 0.0, G_MPS2]]))
    gyro = np.column_stack([np.full(n, rate), np.zeros(n), np.zeros(n)])
    t = (t_s * 1e9).astype(np.int64)
    jittered = t + np.where(np.arange(n) % 2 == 0, 0, 1_000_000)
    for stamps in (t, jittered):
        truth = rate * (stamps - stamps[0]) * 1e-9
        # the gyro alone (Fusion skips a zero accelerometer) integrates w dt from the stamps
        est = estimate_orientation(stamps, np.zeros((n, 3)), gyro)
        _, r = pitch_roll(est.q_xyzw)
        np.testing.assert_allclose(r - r[0], truth, atol=1e-5)
        # with the accelerometer: the start-up (initial gravity averaged over the first
        # 0.25 s of the turn) is pulled onto the truth within 1 s, and no lag remains
        est = estimate_orientation(stamps, f_body, gyro)
        _, r = pitch_roll(est.q_xyzw)
        err = np.angle(np.exp(1j * (r - truth)))
        assert np.max(np.abs(err[200:])) < np.radians(0.01), np.degrees(np.abs(err).max())


def test_absurd_stamps_are_refused_or_bridged() -> None:
    n = 100
    f = np.tile([0.0, 0.0, G_MPS2], (n, 1))
    w = np.zeros((n, 3))
    with pytest.raises(IngestError, match=r"\[/imu\]: nominal IMU rate 1e\+09 Hz"):
        estimate_orientation(np.arange(n, dtype=np.int64), f, w, where="a.bag [/imu]")
    with pytest.raises(IngestError, match="no two increasing stamps"):
        estimate_orientation(np.zeros(n, dtype=np.int64), f, w)
    t = np.arange(n, dtype=np.int64) * 5_000_000
    huge = f.copy()
    huge[10, 2] = 1e300  # g not m/s^2 would be small; this is garbage
    with pytest.raises(IngestError, match=r"linear_acceleration reaches 1e\+300 m/s\^2"):
        estimate_orientation(t, huge, w)
    t[50:] += 60_000_000_000  # a minute's gap, and one step backwards
    t[70] = t[69]
    est = estimate_orientation(t, f, w)
    assert est.n_bad_steps == 2
    assert est.rate_hz == pytest.approx(200.0)


def test_magnetometer_on_other_stamps() -> None:
    t = np.arange(10, dtype=np.int64) * 10_000_000
    tm = t[::2] + 1_000_000
    m = np.column_stack([tm * 1e-9, np.ones(tm.size), np.zeros(tm.size)])
    out = magnetometer_on_stamps(t, tm, m)
    assert np.isnan(out[0]).all()  # before the first reading
    assert np.isnan(out[-1]).all()  # after the last
    np.testing.assert_allclose(out[1:-1, 0], t[1:-1] * 1e-9)
    sparse = magnetometer_on_stamps(t, tm, m, max_gap_s=0.01)  # readings 20 ms apart
    assert np.isnan(sparse[1:-1]).all()
    np.testing.assert_array_equal(magnetometer_on_stamps(t, t, out), out)


def test_zero_quaternions_are_estimated_at_ingest() -> None:
    rec = make_recording(6.0)
    truth = recording_to_run(rec)
    run = recording_to_run(_zero_quaternions(rec))
    md = run.meta.extra["orientation"]
    assert md["source"] == "estimated"
    assert md["reason"] == "all 1200 quaternions are zero or not unit"
    for name in ("pitch", "roll"):
        err = run.data[name].to_numpy() - truth.data[name].to_numpy()
        assert _rms_deg(err) < 0.2, f"{name}: {_rms_deg(err):.3f} deg RMS"
    assert truth.meta.extra["orientation"]["source"] == "recorded"
    assert not [f for f in run.quality if f.code.startswith("imu_") or f.code.startswith("orient")]


def test_partly_zero_and_absent_quaternions() -> None:
    rec = make_recording(4.0)
    imu = rec.messages("/imu")
    q = imu["orientation"].copy()
    q[100:120] = 0.0
    streams = dict(rec.streams, **{"/imu": replace(imu, fields=dict(imu.fields, orientation=q))})
    run = recording_to_run(replace(rec, streams=streams))
    [flag] = [f for f in run.quality if f.code == "orientation_estimated"]
    assert flag.severity == "warning"
    assert "20 of 800 quaternions" in flag.message
    assert run.meta.extra["orientation"]["source"] == "estimated"
    fields = {k: v for k, v in imu.fields.items() if k != "orientation"}
    streams["/imu"] = replace(imu, fields=fields)
    run = recording_to_run(replace(rec, streams=streams))
    assert run.meta.extra["orientation"]["reason"] == "the IMU messages carry no orientation"


def test_channel_map_asks_for_the_estimate(tmp_path: Path) -> None:
    cmap = ChannelMap.from_dict({"imu": {"orientation": "estimate"}})
    assert cmap.imu_orientation == "estimate"
    rec = cmap.apply(make_recording(4.0))
    assert rec.metadata["imu_orientation"] == "estimate"
    run = recording_to_run(rec)
    assert run.meta.extra["orientation"]["source"] == "estimated"
    assert "channel map asks" in run.meta.extra["orientation"]["reason"]
    assert ChannelMap.from_dict({}).imu_orientation == "recorded"
    # another logger's CSV without a quaternion: the request reaches ingest all the same
    n = 50
    cols = ["ax", "ay", "az", "gx", "gy", "gz"]
    table = np.column_stack([np.arange(n) * 0.005, np.tile([0, 0, G_MPS2, 0, 0, 0], (n, 1))])
    csv = tmp_path / "imu.csv"
    csv.write_text(
        "time," + ",".join(cols) + "\n" + "\n".join(",".join(map(str, r)) for r in table)
    )
    cmap = ChannelMap.from_dict(
        {
            "imu": {"orientation": "estimate"},
            "csv": {
                "time_column": "time",
                "time_unit": "s",
                "imu": {"linear_acceleration": cols[:3], "angular_velocity": cols[3:]},
            },
        }
    )
    assert open_recording(csv, channel_map=cmap).metadata["imu_orientation"] == "estimate"
    with pytest.raises(RecordingError, match=r"\[imu\] orientation 'fused' must be one of"):
        ChannelMap.from_dict({"imu": {"orientation": "fused"}})


def test_flat_lined_and_saturated_imu_get_error_flags() -> None:
    n = 800
    rec = make_recording(4.0)
    imu = rec.messages("/imu")
    flat = dict(
        imu.fields,
        orientation=np.zeros((n, 4)),
        linear_acceleration=np.tile([0.0, 0.0, G_MPS2], (n, 1)),
        angular_velocity=np.zeros((n, 3)),
    )
    streams = dict(rec.streams, **{"/imu": replace(imu, fields=flat)})
    run = recording_to_run(replace(rec, streams=streams, source="rig.mcap"))
    [flag] = [f for f in run.quality if f.code == "imu_at_rest"]
    assert flag.severity == "error"
    assert not run.usable
    assert flag.message.startswith("rig.mcap [/imu]: accelerometer and gyro are flat-lined")
    acc = imu["linear_acceleration"].copy()
    acc[:, 2] = 2 * G_MPS2  # clipped at +2 g all run
    [flag] = imu_motion_flags(acc, imu["angular_velocity"], source="rig.mcap", topic="/imu")
    assert flag.code == "imu_saturated"
    assert flag.severity == "error"
    assert "accelerometer sits at its limit" in flag.message
    live = imu_motion_flags(
        imu["linear_acceleration"], imu["angular_velocity"], source="rig.mcap", topic="/imu"
    )
    assert live == []


@pytest.mark.skipif(not ARDRONE.is_file(), reason=f"{ARDRONE} absent (real recordings)")
def test_ardrone_estimate_agrees_with_the_drones_own_fusion(tmp_path: Path) -> None:
    cmap = tmp_path / "ardrone.toml"
    cmap.write_text(
        '[imu]\ntopic = "/ardrone/imu"\norientation = "estimate"\n[mag]\ntopic = "/ardrone/mag"\n'
    )
    rec = open_recording(ARDRONE, channel_map=ChannelMap.load(cmap))
    # the drone writes a unit direction scaled to 1e-4, not a field in tesla: only the
    # direction is used, so it is fused as it is
    field = np.linalg.norm(rec.messages("/imu/mag")["magnetic_field"], axis=1)
    np.testing.assert_allclose(field, 1e-4, rtol=1e-6)
    run = recording_to_run(rec)
    md = run.meta.extra["orientation"]
    assert md["source"] == "estimated"
    assert md["magnetometer_samples"] > 4000
    cmap.write_text('[imu]\ntopic = "/ardrone/imu"\n')  # the drone's own orientation
    own = recording_to_run(open_recording(ARDRONE, channel_map=ChannelMap.load(cmap)))
    assert own.meta.extra["orientation"]["source"] == "recorded"
    p, r = run.data["pitch"].to_numpy(), run.data["roll"].to_numpy()
    p_rec, r_rec = own.data["pitch"].to_numpy(), own.data["roll"].to_numpy()
    d_roll = np.angle(np.exp(1j * (r - r_rec)))
    d_pitch = p - p_rec
    t = run.data["t"].to_numpy()
    flight = (t >= 55) & (t < 87)  # the longest stretch of ordinary flight
    figures = (
        f"RMS difference to the drone's fusion over {t[-1]:.0f} s: roll {_rms_deg(d_roll):.2f}, "
        f"pitch {_rms_deg(d_pitch):.2f} deg; in flight 55-87 s: roll "
        f"{_rms_deg(d_roll[flight]):.2f}, pitch {_rms_deg(d_pitch[flight]):.2f} deg"
    )
    print(figures)
    # measured: 10.0 / 8.1 deg over the whole recording (flips and throws included, and the
    # drone's fusion sits 6-10 deg off its own accelerometer at rest), 5.2 / 4.4 in flight
    assert _rms_deg(d_roll) < 12, figures
    assert _rms_deg(d_pitch) < 12, figures
    assert _rms_deg(d_roll[flight]) < 7, figures
    assert _rms_deg(d_pitch[flight]) < 7, figures
    assert np.corrcoef(p[flight], p_rec[flight])[0, 1] > 0.7, figures
