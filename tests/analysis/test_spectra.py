"""Welch PSD against the white-noise level, Parseval, scipy and the sine's frequency."""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
import pytest
from scipy import signal

from fieldkit.analysis.spectra import WelchSettings, band_power, main_frequency, welch_psd
from fieldkit.core.errors import AnalysisError, ParameterError

mpl.use("Agg")


def test_white_noise_level_and_parseval() -> None:
    # One-sided density of white noise of variance sigma^2 at fs is 2 sigma^2 / fs.
    fs, sigma = 200.0, 0.8
    rng = np.random.default_rng(1)
    x = sigma * rng.standard_normal(int(1000 * fs))
    spec = welch_psd(x, fs)
    level = np.mean(spec.psd[1:-1])
    # ~199 segments x 999 bins average: the estimate's relative std is < 0.3 %; 1 % tolerance.
    assert level == pytest.approx(2 * sigma**2 / fs, rel=1e-2)
    # Parseval: the integral of the density is the variance of the (detrended) signal.
    assert spec.band_power() == pytest.approx(np.var(x), rel=1e-2)
    assert spec.rms() == pytest.approx(np.std(x), rel=5e-3)


def test_matches_scipy_welch_with_stated_parameters() -> None:
    fs = 1000.0
    x = np.random.default_rng(2).standard_normal(30_000)
    spec = welch_psd(x, fs, WelchSettings(segment_s=2.0, overlap=0.25, window="hamming"))
    f, p = signal.welch(x, fs, window="hamming", nperseg=2000, noverlap=500, detrend="constant")
    np.testing.assert_array_equal(spec.f_hz, f)
    np.testing.assert_allclose(spec.psd, p, rtol=1e-12)
    assert spec.nperseg == 2000
    assert spec.n_segments == 1 + (30_000 - 2000) // 1500
    text = spec.describe()
    for part in ("hamming window", "2000 samples (2 s)", "25 % overlap", "df 0.5 Hz"):
        assert part in text


@pytest.mark.parametrize("f0", [0.53, 1.93, 2.47])
def test_main_frequency_of_sine(f0: float) -> None:
    # Bin spacing 0.1 Hz (10 s segments). Without interpolation the answer is the nearest bin
    # (error <= df/2); the log-parabola lands within 0.2 df for a Hann-windowed sine.
    fs = 200.0
    t = np.arange(0.0, 60.0, 1.0 / fs)
    rng = np.random.default_rng(4)
    x = np.sin(2 * np.pi * f0 * t + 1.1) + 0.05 * rng.standard_normal(t.size)
    assert abs(main_frequency(x, fs, interpolate=False) - f0) <= 0.05 + 1e-12
    assert main_frequency(x, fs) == pytest.approx(f0, abs=0.02)


def test_band_power_of_two_tones() -> None:
    # Two sines, amplitudes 1 and 0.5 at 1 Hz and 4 Hz: band powers 1/2 and 1/8 [unit^2].
    fs = 100.0
    t = np.arange(0.0, 200.0, 1.0 / fs)
    x = np.sin(2 * np.pi * 1.0 * t) + 0.5 * np.sin(2 * np.pi * 4.0 * t)
    spec = welch_psd(x, fs)
    # Hann leakage spreads each tone over +-2 bins (0.2 Hz); the bands are 0.5 Hz wide.
    assert band_power(spec, 0.5, 1.5) == pytest.approx(0.5, rel=1e-3)
    assert spec.band_power(3.5, 4.5) == pytest.approx(0.125, rel=1e-3)
    assert spec.main_frequency(2.0, 10.0) == pytest.approx(4.0, abs=1e-6)


def test_to_pandas_and_plot_show_the_parameters() -> None:
    x = np.random.default_rng(0).standard_normal(4000)
    spec = welch_psd(x, 200.0, channel="body_acc", unit="m/s^2")
    df = spec.to_pandas()
    assert list(df.columns) == ["f", "psd"]
    assert df.attrs["unit"] == "(m/s^2)^2/Hz"
    fig = spec.plot()
    ax = fig.axes[0]
    assert ax.get_xlabel() == "Frequency [Hz]"
    assert ax.get_ylabel() == "PSD [(m/s²)²/Hz]"
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "hann window" in texts
    assert "50 % overlap" in texts
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_errors() -> None:
    with pytest.raises(AnalysisError, match=r"roll_acc: 100 samples \(0.5 s\) is shorter than one"):
        welch_psd(np.ones(100), 200.0, WelchSettings(adapt=False), channel="roll_acc")
    with pytest.raises(ParameterError, match="overlap must be in"):
        WelchSettings(overlap=1.0)
    with pytest.raises(ParameterError, match="window 'nope'"):
        WelchSettings(window="nope")
    spec = welch_psd(np.random.default_rng(0).standard_normal(4000), 200.0)
    with pytest.raises(AnalysisError, match="no frequency bin"):
        spec.main_frequency(200.0, 300.0)


def test_a_run_shorter_than_a_segment_gets_a_shorter_segment_stated() -> None:
    # the committed sample's runs: 8 s at 200 Hz, shorter than the default 10 s segment
    x = np.random.default_rng(1).standard_normal(1600)
    spec = welch_psd(x, 200.0, channel="body_acc", unit="m/s^2")
    # the largest power of two that still averages 4 half-overlapping segments
    assert spec.nperseg == 512
    assert spec.n_segments == 1 + (1600 - 512) // 256 >= 4
    assert spec.df_hz == pytest.approx(200.0 / 512)
    text = spec.describe()
    assert "shortened from 10 s to fit the 8 s signal" in text
    assert "resolution df 0.391 Hz" in text
    # Parseval holds with the shorter segment too
    assert spec.band_power() == pytest.approx(np.var(x), rel=0.15)
    # a signal that holds one segment keeps it, unchanged
    long = welch_psd(np.random.default_rng(2).standard_normal(2000), 200.0)
    assert long.nperseg == 2000
    assert "shortened" not in long.describe()


def test_an_explicit_segment_is_kept_and_the_error_names_the_cli_option() -> None:
    x = np.random.default_rng(1).standard_normal(1600)
    with pytest.raises(AnalysisError) as err:
        welch_psd(x, 200.0, WelchSettings(segment_s=10.0, adapt=False), channel="body_acc")
    assert "--psd-segment" in str(err.value)
    assert "WelchSettings" not in str(err.value)
    spec = welch_psd(x, 200.0, WelchSettings(segment_s=4.0, adapt=False))
    assert spec.nperseg == 800
