"""Time base: clock offsets, cleaning, gaps, jitter, anti-aliased resampling."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from fieldkit.core.errors import IngestError
from fieldkit.ingest.timebase import (
    CLOCK_TOLERANCE_S,
    PASSBAND_FRACTION,
    STOPBAND_ATTENUATION_DB,
    analyse,
    antialias_taps,
    clean_stamps,
    clock_corrections,
    common_clock_ns,
    grid_rate_hz,
    log_offset_ns,
    resample_to_grid,
    resample_uniform,
)


def test_offsets_measured_and_only_unsynchronised_clocks_corrected() -> None:
    rng = np.random.default_rng(1)
    n = 5000
    stamp = 1_000_000_000 + np.arange(n, dtype=np.int64) * 5_000_000  # 200 Hz sensor clock
    latency = rng.exponential(1e6, n).astype(np.int64)  # ~1 ms transport, one-sided
    imu_log = stamp + latency
    daq_log = stamp + 10_000_000 + latency  # 10 ms blocks: batching, same clock
    gps_log = stamp + 3_200_000_000 + latency  # a receiver 3.2 s behind: unsynchronised
    offsets = {
        "/imu": log_offset_ns(stamp, imu_log),
        "/daq": log_offset_ns(stamp, daq_log),
        "/gps": log_offset_ns(stamp, gps_log),
    }
    # the median of log - stamp is offset + median latency (ln 2 * 1 ms, exponential)
    assert offsets["/imu"] == pytest.approx(np.log(2) * 1e6, abs=0.1e6)
    corr = clock_corrections(offsets, "/imu")
    assert corr["/imu"] == 0
    assert corr["/daq"] == 0  # within CLOCK_TOLERANCE_S: latency, not a clock error
    assert corr["/gps"] == pytest.approx(3_200_000_000, abs=1e5)
    assert CLOCK_TOLERANCE_S < 3.2
    t = common_clock_ns(stamp, gps_log, "header", correction_ns=corr["/gps"])
    np.testing.assert_array_equal(t, stamp + corr["/gps"])  # regular steps kept
    np.testing.assert_array_equal(common_clock_ns(stamp, gps_log, "log"), gps_log)
    with pytest.raises(IngestError, match=r"topic '/imu': unknown time base 'gps'"):
        common_clock_ns(stamp, imu_log, "gps", topic="/imu")


def test_clean_stamps_orders_and_drops_duplicates() -> None:
    t = np.array([0, 10, 20, 20, 40, 30, 50], dtype=np.int64)
    c = clean_stamps(t)
    np.testing.assert_array_equal(c.t_ns, [0, 10, 20, 30, 40, 50])
    np.testing.assert_array_equal(t[c.keep], c.t_ns)
    assert c.n_duplicates == 1
    assert c.n_backward == 1
    assert np.all(np.diff(c.t_ns) > 0)


def test_analyse_finds_rate_jitter_and_gaps() -> None:
    rng = np.random.default_rng(2)
    period = 1_000_000  # 1 kHz
    t = np.arange(10_000, dtype=np.int64) * period
    t = t + rng.normal(0, 20_000, t.size).astype(np.int64)  # 20 us jitter
    keep = np.ones(t.size, bool)
    keep[3000:3100] = False  # 0.1 s dropout after sample 2999
    keep[7000:7002] = False  # 2 lost samples
    c = clean_stamps(t[keep])
    timing = analyse("/daq/analog", c, origin_ns=0)
    assert timing.rate_hz == pytest.approx(1000.0, rel=1e-3)
    assert timing.jitter_s == pytest.approx(np.sqrt(2) * 20e-6, rel=0.1)  # diff of iid jitter
    assert len(timing.gaps) == 2
    assert timing.gaps[0].start_s == pytest.approx(2.999, abs=1e-4)
    assert timing.gaps[0].duration_s == pytest.approx(0.100, abs=1e-4)
    assert timing.gaps[1].duration_s == pytest.approx(0.002, abs=1e-4)
    assert timing.longest_gap_s == pytest.approx(0.1, abs=1e-4)
    assert timing.gap_total_s == pytest.approx(0.102, abs=2e-4)


def test_grid_rate_snaps_drifting_clocks_only() -> None:
    assert grid_rate_hz(999.7) == 1000.0
    assert grid_rate_hz(200.4) == 200.0
    assert grid_rate_hz(37.3) == 37.3  # 0.8 % off 37 Hz: a real rate, kept


@pytest.mark.parametrize(("fs_in", "fs_out"), [(1000.0, 200.0), (400.0, 200.0), (250.0, 200.0)])
def test_antialias_filter_meets_its_specification(fs_in: float, fs_out: float) -> None:
    """Checked on the FIR's own frequency response, at the up-sampled design rate."""
    from fractions import Fraction

    up = Fraction(fs_out / fs_in).limit_denominator(1000).numerator
    taps = antialias_taps(fs_in, fs_out)
    nyq = 0.5 * min(fs_in, fs_out)
    f = np.linspace(0, 0.5 * fs_in * up, 20000)
    _, h = signal.freqz(taps, worN=f, fs=fs_in * up)
    mag = np.abs(h)
    assert np.max(np.abs(mag[f <= PASSBAND_FRACTION * nyq] - 1)) < 1e-3  # ripple < 0.1 %
    stop = 20 * np.log10(np.max(mag[f >= nyq]))
    assert stop <= -STOPBAND_ATTENUATION_DB


@pytest.mark.parametrize("tone_hz", [101.0, 130.0, 250.0, 420.0])
def test_tone_above_new_nyquist_is_attenuated_more_than_40_db(tone_hz: float) -> None:
    fs_in, fs_out = 1000.0, 200.0
    t = np.arange(20_000) / fs_in
    x = np.sin(2 * np.pi * tone_hz * t)
    y = resample_uniform(x, fs_in, fs_out)
    core = y[200:-200]  # away from the ends
    atten_db = 20 * np.log10(np.sqrt(np.mean(core**2)) / np.sqrt(0.5))
    assert atten_db < -40.0
    # the naive decimation the filter replaces aliases the tone at full amplitude
    naive = x[::5]
    assert 20 * np.log10(np.sqrt(np.mean(naive**2)) / np.sqrt(0.5)) > -3.0 or tone_hz == 250.0


def test_passband_tone_survives_resampling_in_phase() -> None:
    fs_in, fs_out = 1000.0, 200.0
    t = np.arange(20_000) / fs_in
    y = resample_uniform(np.sin(2 * np.pi * 10.0 * t) + 9.81, fs_in, fs_out)
    expect = np.sin(2 * np.pi * 10.0 * np.arange(y.size) / fs_out) + 9.81
    np.testing.assert_allclose(y[20:-20], expect[20:-20], atol=2e-3)  # ripple 1e-3 x amp
    # padtype="line": no ringing of the 9.81 offset at the ends
    np.testing.assert_allclose(y[:20], expect[:20], atol=0.05)


def test_resample_to_grid_handles_offset_jitter_and_slow_streams() -> None:
    rng = np.random.default_rng(3)
    f0 = 3.0
    t = 0.0004 + np.arange(10_000) / 1000.0 + rng.normal(0, 5e-6, 10_000)
    x = np.column_stack([np.sin(2 * np.pi * f0 * t), np.cos(2 * np.pi * f0 * t)])
    y = resample_to_grid(t, x, 1000.0, 200.0, 1900)
    tg = np.arange(1900) / 200.0
    np.testing.assert_allclose(y[5:-5, 0], np.sin(2 * np.pi * f0 * tg[5:-5]), atol=1e-3)
    np.testing.assert_allclose(y[5:-5, 1], np.cos(2 * np.pi * f0 * tg[5:-5]), atol=1e-3)
    ts = np.arange(0, 10.0, 0.1)  # a 10 Hz speed stream: linear interpolation
    v = resample_to_grid(ts, 4.0 + 0.1 * ts, 10.0, 200.0, 1900)
    np.testing.assert_allclose(v, 4.0 + 0.1 * tg, atol=1e-12)


def test_samples_already_on_the_grid_give_the_interpolated_result() -> None:
    """The shortcut for a DAQ on the run's clock equals the general (jittered) path."""
    t = -0.0123 + np.arange(5000) / 1000.0  # starts 12.3 samples before the origin
    t = np.round(t * 1000) / 1000  # on the 1 kHz grid exactly
    x = np.sin(2 * np.pi * 2.0 * t)
    fast = resample_to_grid(t, x, 1000.0, 200.0, 980)
    slow = resample_to_grid(t + 1e-7, x, 1000.0, 200.0, 980)  # off the grid: interpolated
    np.testing.assert_allclose(fast, slow, atol=2e-6)  # 0.1 us shift of a 2 Hz sine
    np.testing.assert_allclose(
        fast[10:-10], np.sin(2 * np.pi * 2.0 * np.arange(980) / 200)[10:-10], atol=2e-3
    )
