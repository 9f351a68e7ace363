"""Clock alignment: offsets and drifts against clocks applied here, the filter delay against
its closed form, and every failure flagged with its reason."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from fieldkit.ingest.align import (
    ClockFit,
    SensorFilter,
    align_sync,
    align_xcorr,
    gps_seconds_to_unix_ns,
    pulse_edges,
    robust_line,
    trusted,
)

T0_NS = 1_718_442_005_000_000_000
FS = 1000.0
IMU_FILTER = SensorFilter(2, 50.0, FS)
STRUT_FILTER = SensorFilter(2, 100.0, FS)


def _motion(seconds: float, seed: int) -> np.ndarray:
    """Band-limited random vertical acceleration (0.5-12 Hz) at 1 kHz [m/s^2]."""
    rng = np.random.default_rng(seed)
    sos = signal.butter(4, [0.5, 12.0], btype="bandpass", fs=FS, output="sos")
    return np.asarray(signal.sosfilt(sos, rng.normal(0.0, 5.0, round(seconds * FS))))


def _pair(
    offset_s: float, drift_ppm: float, *, seconds: float = 40.0, seed: int = 1, noise: float = 0.02
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A strut-like reference at 1 kHz and an IMU-like copy at 200 Hz on a clock
    ``t = t_ref + offset + drift (t_ref - T0)``, each through its sensor's low-pass."""
    a = _motion(seconds, seed)
    rng = np.random.default_rng(seed + 100)
    t_ref = T0_NS + np.arange(a.size, dtype=np.int64) * 1_000_000
    b, c = signal.butter(STRUT_FILTER.order, STRUT_FILTER.cutoff_hz, fs=FS)
    ref = signal.lfilter(b, c, a) + rng.normal(0.0, noise, a.size)
    b, c = signal.butter(IMU_FILTER.order, IMU_FILTER.cutoff_hz, fs=FS)
    imu = (signal.lfilter(b, c, a) + 9.81)[::5] + rng.normal(0.0, noise, a.size // 5)
    t_true = t_ref[::5]
    d = (t_true - T0_NS).astype(np.float64)
    t_file = t_true + np.rint(offset_s * 1e9 + drift_ppm * 1e-6 * d).astype(np.int64)
    return t_ref, ref, t_file, imu


@pytest.mark.parametrize(("offset_s", "drift_ppm"), [(0.0, 0.0), (1.2345, 73.0), (-0.4, -95.0)])
def test_xcorr_recovers_offset_and_drift(offset_s: float, drift_ppm: float) -> None:
    t_ref, ref, t_file, imu = _pair(offset_s, drift_ppm)
    fit = align_xcorr(
        t_ref, ref, t_file, imu, file="imu", ref_filter=STRUT_FILTER, file_filter=IMU_FILTER
    )
    assert fit.quality == "good", fit.reason
    assert abs(fit.offset_s - offset_s) < 1e-4
    assert abs(fit.drift_ppm - drift_ppm) < 5.0
    assert abs(fit.offset_s - offset_s) < 5 * fit.offset_sigma_s + 2e-5
    assert fit.anchor_ns == T0_NS
    assert fit.n_points >= 5


def test_without_the_filters_the_estimate_holds_their_delay() -> None:
    """The uncorrected estimate is the clock plus the difference of the two filters' group
    delays; for a 2nd-order Butterworth the delay at DC is sqrt(2) / (2 pi f_c)."""
    t_ref, ref, t_file, imu = _pair(0.5, 0.0)
    raw = align_xcorr(t_ref, ref, t_file, imu, file="imu")
    closed_form = math.sqrt(2) / (2 * math.pi) * (1 / 50.0 - 1 / 100.0)
    assert abs(IMU_FILTER.group_delay_s() - STRUT_FILTER.group_delay_s() - closed_form) < 2e-4
    assert abs((raw.offset_s - 0.5) - closed_form) < 4e-4
    fixed = align_xcorr(
        t_ref, ref, t_file, imu, file="imu", ref_filter=STRUT_FILTER, file_filter=IMU_FILTER
    )
    assert abs(fixed.offset_s - 0.5) < 1e-4


def test_mapping_inverts_the_clock_model() -> None:
    fit = ClockFit("f", "xcorr", 1.5, 0.0, 80.0, 0.0, "good", anchor_ns=T0_NS)
    t_ref = T0_NS + np.arange(0, 60_000_000_000, 7_000_000_000, dtype=np.int64)
    t_file = t_ref + np.rint(1.5e9 + 80e-6 * (t_ref - T0_NS)).astype(np.int64)
    assert np.max(np.abs(fit.to_reference_ns(t_file) - t_ref)) <= 1
    assert np.array_equal(trusted("f").to_reference_ns(t_ref), t_ref)


def test_uncorrelated_signals_are_flagged_unusable() -> None:
    t_ref, ref, t_file, _ = _pair(0.3, 0.0, seed=1)
    _, _, _, other = _pair(0.3, 0.0, seed=2)
    fit = align_xcorr(t_ref, ref, t_file, other, file="imu.mcap")
    assert fit.quality == "failed"
    assert "correlation" in fit.reason
    flag = fit.flag()
    assert flag is not None
    assert flag.severity == "error"
    assert "imu.mcap" in flag.message


def test_a_flat_reference_is_flagged_unusable() -> None:
    t_ref, ref, t_file, imu = _pair(0.3, 0.0)
    fit = align_xcorr(t_ref, np.full(ref.size, 9.81), t_file, imu, file="imu")
    assert fit.quality == "failed"
    assert "flat" in fit.reason
    assert fit.flag() is not None
    assert not fit.usable
    # a failed fit maps nothing: its times are never silently shifted
    assert np.array_equal(fit.to_reference_ns(t_file), t_file)


def test_periodic_motion_is_ambiguous() -> None:
    t = np.arange(0, 40.0, 1e-3)
    sine = np.sin(2 * np.pi * 2.0 * t)
    t_ref = T0_NS + np.arange(t.size, dtype=np.int64) * 1_000_000
    fit = align_xcorr(t_ref, sine, t_ref[::5] + 300_000_000, sine[::5], file="imu")
    assert fit.quality == "failed"
    assert "ambiguous" in fit.reason


def _pulses(seconds: int, ahead_ns: int) -> tuple[np.ndarray, np.ndarray]:
    t = T0_NS + np.arange(seconds * 1000, dtype=np.int64) * 1_000_000
    level = np.where(np.mod(t + ahead_ns, 1_000_000_000) < 100_000_000, 5.0, 0.0)
    return t, level


def test_sync_recovers_offset_and_drift_from_gnss_seconds() -> None:
    ahead_ns = 123_456_789  # GNSS time minus the DAQ clock
    t, level = _pulses(50, ahead_ns)
    edges = pulse_edges(t, level)
    true_edges = np.arange(1, 51) * 1_000_000_000 + T0_NS - ahead_ns
    assert edges.size == 50
    assert np.max(np.abs(edges - true_edges)) <= 500_000  # half a DAQ sample
    offset_s, drift_ppm, latency_s = -1.7, 42.0, 3e-4
    rng = np.random.default_rng(5)
    delay = latency_s + rng.uniform(-2e-4, 2e-4, true_edges.size)
    t_sent = true_edges + np.rint(delay * 1e9).astype(np.int64)
    t_msg = t_sent + np.rint(offset_s * 1e9 + drift_ppm * 1e-6 * (t_sent - T0_NS)).astype(np.int64)
    gps = (true_edges + ahead_ns) // 1_000_000_000 - 315_964_800 + 18
    names = gps_seconds_to_unix_ns(gps // 604_800, gps % 604_800)
    assert np.array_equal(names, true_edges + ahead_ns)
    fit = align_sync(
        edges, t_msg, file="can", anchor_ns=T0_NS, message_second_ns=names, latency_s=latency_s
    )
    assert fit.quality == "good", fit.reason
    assert abs(fit.offset_s - offset_s) < 6e-4  # the edge is known to half a sample
    assert abs(fit.drift_ppm - drift_ppm) < 5.0


def test_no_pulses_and_unpaired_messages_are_flagged() -> None:
    t, _ = _pulses(20, 0)
    none = align_sync(pulse_edges(t, np.zeros(t.size)), t[:10], file="can", anchor_ns=T0_NS)
    assert none.quality == "failed"
    assert "0 sync pulses" in none.reason
    t, level = _pulses(20, 0)
    far = np.arange(5) * 1_000_000_000 + T0_NS + 10**12  # names far from every edge
    lost = align_sync(
        pulse_edges(t, level), far, file="can", anchor_ns=T0_NS, message_second_ns=far
    )
    assert lost.quality == "failed"
    assert "pair" in lost.reason


def test_robust_line_drops_an_outlier_and_reports_errors() -> None:
    x = np.linspace(0, 40, 9)
    y = 0.25 + 5e-5 * x + np.random.default_rng(0).normal(0, 1e-5, x.size)
    y[4] += 0.05
    line = robust_line(x, y)
    assert line.n == 8
    assert abs(line.a - 0.25) < 5e-5
    assert abs(line.b - 5e-5) < 2e-6
    assert 0 < line.sigma_a < 5e-5


def test_hostile_stamps_are_refused_before_any_grid() -> None:
    t_ref, ref, t_file, imu = _pair(0.3, 0.0, seconds=12.0)
    spread = t_file.copy()
    spread[-1] = spread[0] + 10**18  # one stamp 30 years on
    fit = align_xcorr(t_ref, ref, spread, imu, file="imu")
    assert fit.quality == "failed"
    assert "spread" in fit.reason
    far = align_xcorr(t_ref, ref, t_file + 3_600_000_000_000, imu, file="imu")
    assert far.quality == "failed"
    assert "overlap" in far.reason
