"""Sensor models: transfer functions both ways, saturation, quantisation, noise, bandwidth."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal
from scipy.spatial.transform import Rotation

from fieldkit.core.errors import CalibrationError, ParameterError
from fieldkit.sensors import (
    ANALOG_CHANNELS,
    G_MPS2,
    AnalogSensor,
    Calibration,
    DaqSpec,
    SensorTruth,
    sensor_set,
)
from fieldkit.sensors.imu import (
    N100_MINI,
    quat_from_rpy,
    quat_multiply,
    rotate_to_body,
    rpy_from_quat,
)

SET = sensor_set("table5")
ANALOG = {
    "accelerometer": SET.accelerometer,
    "displacement": SET.displacement,
    "pressure": SET.pressure,
    "valve_command": SET.valve,
}


@pytest.mark.parametrize(
    ("kind", "lo", "hi", "v_lo", "v_hi"),
    [  # Table 5: range and output span of each sensor
        ("accelerometer", -5 * G_MPS2, 5 * G_MPS2, 1.0, 5.0),
        ("displacement", 0.0, 1.0, 0.0, 5.0),
        ("pressure", 0.0, 30e6, 0.0, 5.0),
        ("valve_command", 0.0, 24.0, 0.0, 24.0),
    ],
)
def test_table5_span_and_inverse(kind: str, lo: float, hi: float, v_lo: float, v_hi: float) -> None:
    s = ANALOG[kind]
    np.testing.assert_allclose(
        s.to_volts([lo, (lo + hi) / 2, hi]), [v_lo, (v_lo + v_hi) / 2, v_hi], rtol=0, atol=1e-12
    )
    x = np.random.default_rng(1).uniform(lo, hi, 1000)
    # both directions are one affine map and its inverse: exact to rounding
    np.testing.assert_allclose(s.from_volts(s.to_volts(x)), x, rtol=1e-12, atol=1e-9 * (hi - lo))
    cal = s.calibration("c")
    np.testing.assert_allclose(cal.from_volts(s.to_volts(x)), x, rtol=1e-12, atol=1e-9 * (hi - lo))


def test_saturation_at_span_ends() -> None:
    s = SET.accelerometer
    v = s.to_volts([-20 * G_MPS2, -5 * G_MPS2, 7 * G_MPS2])
    np.testing.assert_array_equal(v, [1.0, 1.0, 5.0])
    cal = s.calibration("acc_fl", SET.daq)
    assert cal.saturated(v).tolist() == [True, True, True]
    assert not cal.saturated(s.to_volts(0.0)).any()
    # a 1-5 V live zero reading 0 V is a broken wire, not a measurement
    assert cal.out_of_range([0.0, 3.0, 5.05, 5.3]).tolist() == [True, False, False, True]


def test_daq_quantisation_step_and_clip() -> None:
    daq = DaqSpec()  # 16 bit over +-10 V (assumed)
    assert daq.lsb_v == pytest.approx(20.0 / 65536)
    v = np.random.default_rng(2).uniform(-9.9, 9.9, 10000)
    q = daq.quantise(v).astype(np.float64)
    assert np.abs(q - v).max() <= daq.lsb_v / 2 + 1e-6  # rounding to the nearest code
    codes = (q - daq.range_lo_v) / daq.lsb_v
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-3)  # every value is a code
    assert daq.quantise([-50.0, 50.0]).tolist() == [-10.0, 10.0 - daq.lsb_v]
    # in engineering units one step of the displacement channel is 1 m / 5 V * LSB
    cal = SET.displacement.calibration("disp_fl", daq)
    assert cal.step == pytest.approx(daq.lsb_v / 5.0)


def test_valve_command_dac() -> None:
    v = SET.command_volts(np.array([-3.0, 0.0, 12.0, 12.0013, 30.0]))
    step = 24.0 / 4096
    assert v[0] == 0.0
    assert v[-1] == pytest.approx(24.0 - step)
    np.testing.assert_allclose(
        v[1:4], np.rint(np.array([0.0, 12.0, 12.0013]) / step) * step, atol=1e-6
    )


def test_noise_density_matches_welch() -> None:
    s = AnalogSensor(
        "pressure", "Pa", 0.0, 30e6, 0.0, 5.0, noise_density=2e3, bandwidth_hz=200.0, filter_order=1
    )
    fs = 1000.0
    v = s.simulate(np.full(200_000, 10e6), fs, np.random.default_rng(3), daq=None, bias=0.0)
    x = s.from_volts(v.astype(np.float64))
    f, pxx = signal.welch(x - x.mean(), fs=fs, nperseg=1000)
    band = (f > 5) & (f < 40)  # well inside the passband, |H| > 0.98
    h = np.abs(signal.freqz(*s.lowpass(fs), worN=f[band], fs=fs)[1]) ** 2
    # 200 averaged segments x 35 bins: the mean ratio is within a few percent of 1
    assert np.mean(pxx[band] / h) == pytest.approx(s.noise_density**2, rel=0.05)


@pytest.mark.parametrize("sensor", [SET.accelerometer, SET.displacement, SET.pressure])
def test_bandwidth_is_minus_3db(sensor: AnalogSensor) -> None:
    fs = 1000.0
    fc = sensor.bandwidth_hz
    assert fc is not None
    t = np.arange(20_000) / fs
    mid = (sensor.range_lo + sensor.range_hi) / 2
    amp = (sensor.range_hi - sensor.range_lo) * 0.1
    quiet = AnalogSensor(
        sensor.kind,
        sensor.unit,
        sensor.range_lo,
        sensor.range_hi,
        sensor.volts_lo,
        sensor.volts_hi,
        bandwidth_hz=fc,
        filter_order=sensor.filter_order,
    )
    y = quiet.from_volts(
        quiet.simulate(
            mid + amp * np.sin(2 * np.pi * fc * t), fs, np.random.default_rng(0), bias=0.0
        )
    )
    tail = slice(5000, None)  # after the start-up transient
    fit = np.linalg.lstsq(
        np.column_stack(
            [
                np.sin(2 * np.pi * fc * t[tail]),
                np.cos(2 * np.pi * fc * t[tail]),
                np.ones(t[tail].size),
            ]
        ),
        y[tail],
        rcond=None,
    )[0]
    # Butterworth of any order: |H(fc)| = 1/sqrt(2) (bilinear transform pre-warped at fc);
    # float32 volts limit the fit to ~1e-6
    assert np.hypot(fit[0], fit[1]) / amp == pytest.approx(1 / np.sqrt(2), rel=1e-4)


def test_bias_is_drawn_per_sensor_with_its_sigma() -> None:
    s = SET.accelerometer
    quiet = AnalogSensor(
        s.kind, s.unit, s.range_lo, s.range_hi, s.volts_lo, s.volts_hi, bias_sigma=s.bias_sigma
    )
    v = quiet.simulate(np.zeros((10, 4000)), 1000.0, np.random.default_rng(4))
    bias = quiet.from_volts(v[0].astype(np.float64))
    # 4000 draws: the sample std is within 5 % of sigma (its std is sigma/sqrt(2n) = 1.1 %)
    assert bias.std() == pytest.approx(s.bias_sigma, rel=0.05)
    fixed = quiet.simulate(np.zeros(100), 1000.0, np.random.default_rng(4), bias=0.5)
    np.testing.assert_allclose(quiet.from_volts(fixed.astype(np.float64)), 0.5, atol=1e-5)


def _truth(n: int = 4000, pitch: float = 0.0, roll: float = 0.0) -> SensorTruth:
    z = np.zeros(n)
    return SensorTruth(
        1000.0,
        z.copy(),
        np.full(n, pitch),
        np.full(n, roll),
        z.copy(),
        z.copy(),
        np.zeros((n, 4)),
        np.zeros((n, 4)),
        np.full((n, 4), 8e6),
    )


def test_simulate_is_deterministic_by_seed() -> None:
    a = SET.simulate(_truth(), seed=7)
    b = SET.simulate(_truth(), seed=7)
    c = SET.simulate(_truth(), seed=8)
    assert a.volts.tobytes() == b.volts.tobytes()
    assert a.imu.linear_acceleration.tobytes() == b.imu.linear_acceleration.tobytes()
    assert a.volts.tobytes() != c.volts.tobytes()


def test_simulated_analog_reads_back_the_truth() -> None:
    r = SET.simulate(_truth(), seed=1)
    cal = SET.calibration()
    assert r.channels == ANALOG_CHANNELS
    assert r.volts.shape == (len(r.stamp_ns), len(ANALOG_CHANNELS))
    acc = cal.apply("acc_fl", r.channel("acc_fl"))
    # at rest the strut accelerometer reads +1 g, off by its bias (10 mg sigma: 5 sigma bound)
    assert acc.mean() == pytest.approx(G_MPS2, abs=5 * SET.accelerometer.bias_sigma)
    disp = cal.apply("disp_rr", r.channel("disp_rr"))
    assert disp.mean() == pytest.approx(SET.displacement_static_m, abs=5e-3)
    press = cal.apply("press_fr", r.channel("press_fr"))
    assert press.mean() == pytest.approx(8e6, abs=5 * SET.pressure.bias_sigma)


def test_imu_reads_gravity_in_the_tilted_body_frame() -> None:
    pitch, roll = 0.05, -0.03
    r = SET.simulate(_truth(pitch=pitch, roll=roll), seed=2)
    assert np.all(np.diff(r.imu_stamp_ns) == 5_000_000)  # 200 Hz
    f = r.imu.linear_acceleration.mean(axis=0)
    # independent reference: scipy's rotation of the world specific force (0, 0, g)
    expect = Rotation.from_euler("ZYX", [0.0, pitch, roll]).inv().apply([0.0, 0.0, G_MPS2])
    np.testing.assert_allclose(f, expect, atol=5 * N100_MINI.accel.bias_sigma)
    rpy = rpy_from_quat(r.imu.orientation).mean(axis=0)
    np.testing.assert_allclose(rpy[:2], [roll, pitch], atol=5 * N100_MINI.tilt_bias_sigma_rad)


def test_quaternion_helpers_match_scipy() -> None:
    rng = np.random.default_rng(5)
    rpy = rng.uniform(-1, 1, (50, 3))
    q = quat_from_rpy(rpy[:, 0], rpy[:, 1], rpy[:, 2])
    ref = Rotation.from_euler("ZYX", rpy[:, ::-1])
    np.testing.assert_allclose(np.abs(np.sum(q * ref.as_quat(), axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(rpy_from_quat(q), rpy, atol=1e-12)
    v = rng.normal(size=(50, 3))
    np.testing.assert_allclose(rotate_to_body(q, v), ref.inv().apply(v), atol=1e-12)
    p = quat_from_rpy(*rng.uniform(-1, 1, 3))
    pq = quat_multiply(np.broadcast_to(p, q.shape), q)
    want = (Rotation.from_quat(p) * ref).as_quat()
    np.testing.assert_allclose(np.abs(np.sum(pq * want, axis=1)), 1.0, atol=1e-12)


def test_calibration_json_round_trip_and_errors() -> None:
    cal = SET.calibration()
    assert Calibration.from_json(cal.to_json()) == cal
    assert len(cal) == 20
    assert "lift_fl" in cal
    with pytest.raises(CalibrationError, match=r"no calibration for channel 'x'; .*acc_fl"):
        cal["x"]
    with pytest.raises(CalibrationError, match=r"cal\.json: not a fieldkit calibration"):
        Calibration.from_json('{"a": 1}', source="cal.json")
    with pytest.raises(CalibrationError, match=r"cal\.json: the calibration is not valid JSON"):
        Calibration.from_json("{", source="cal.json")
    with pytest.raises(CalibrationError, match="more than once"):
        Calibration(cal.channels + cal.channels[:1])


def test_preset_lookup_and_parameter_errors() -> None:
    with pytest.raises(ParameterError, match=r"unknown sensor set 'x'; valid names are: table5"):
        sensor_set("x")
    with pytest.raises(ParameterError, match="filter order 3 must be 1 or 2"):
        AnalogSensor("a", "m", 0, 1, 0, 5, filter_order=3)
    with pytest.raises(ParameterError, match="must lie below the Nyquist"):
        AnalogSensor("a", "m", 0, 1, 0, 5, bandwidth_hz=600.0).lowpass(1000.0)
    with pytest.raises(ParameterError, match=r"corner_acc must have shape \(10, 4\)"):
        SensorTruth(
            1000.0,
            *(np.zeros(10) for _ in range(5)),
            np.zeros((10, 3)),
            np.zeros((10, 4)),
            np.zeros((10, 4)),
        )
