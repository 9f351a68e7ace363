"""ISO 2631-1 weightings and comfort metrics against the standard's tables and closed forms."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from fieldkit.analysis.comfort import (
    WEIGHTINGS,
    WeightingSpec,
    apply_weighting,
    comfort,
    crest_factor,
    digital_weighting,
    mtvv,
    running_rms,
    vdv,
    weight_fft,
    weighting,
)
from fieldkit.core.errors import AnalysisError, ParameterError

# ISO 2631-1:1997 Table 3 (the same values as ISO 8041's), weighting factors x 1000 at the
# nominal one-third-octave band centres [Hz]. The standard prints three significant figures,
# so a value is off by up to half a unit in its last digit: <= 0.5 % of a value that starts
# with 1 (100..199). Computed at the nominal (not the exact 10^(n/10)) frequencies, the
# largest deviation over these rows is 0.36 %; the tolerance is 0.5 %.
ISO_TABLE_RTOL = 5e-3
ISO_TABLE_3 = Path(__file__).with_name("iso2631_table3.csv")
"""That table's Wk, Wd and We columns (a blank where the standard prints no value)."""


def iso_table(name: str) -> dict[float, float]:
    """Band centre [Hz] -> weighting factor x 1000 of column ``name`` of :data:`ISO_TABLE_3`."""
    with ISO_TABLE_3.open(newline="", encoding="utf-8") as fh:
        return {float(r["f_hz"]): float(r[name]) for r in csv.DictReader(fh) if r[name]}


@pytest.mark.parametrize("name", ["Wk", "Wd", "We"])
def test_weighting_matches_iso_table(name: str) -> None:
    table = iso_table(name)
    f = np.array(list(table))
    expected = np.array(list(table.values())) / 1000.0
    np.testing.assert_allclose(weighting(name).magnitude(f), expected, rtol=ISO_TABLE_RTOL)


def test_weighting_check_values() -> None:
    # check values of the weightings: |Wk| 0.418, 0.482, 0.967, 1.054, 1.036 and |Wd(1 Hz)| 1.011,
    # printed to 3 decimals: half a unit of the last digit is 5e-4.
    wk = weighting("Wk").magnitude([0.5, 1.0, 4.0, 6.3, 8.0])
    np.testing.assert_allclose(wk, [0.418, 0.482, 0.967, 1.054, 1.036], atol=1.5e-3)
    assert weighting("wd").magnitude(1.0) == pytest.approx(1.011, abs=1e-3)


def test_upward_step_reading() -> None:
    # The upward step has unit gain at high frequency and (f5/f6)^2 at 0 Hz; a unit-DC-gain
    # step would double |Wk| everywhere and miss the table by ~100 %.
    wk = weighting("Wk")
    no_step = WeightingSpec("Wk-no-step", "", 0.4, 100.0, 12.5, 12.5, 0.63)
    f = np.array([0.05, 1000.0])
    ratio = wk.magnitude(f) / no_step.magnitude(f)
    np.testing.assert_allclose(ratio, [(2.37 / 3.35) ** 2, 1.0], rtol=2e-3)


@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_transfer_function_polynomials_agree_with_stages(name: str) -> None:
    # Second implementation: the product polynomial evaluated by scipy.signal.freqs.
    spec = weighting(name)
    b, a = spec.analog_tf()
    f = np.logspace(-1.5, 2.7, 60)
    _, h = signal.freqs(b, a, worN=2 * np.pi * f)
    np.testing.assert_allclose(h, spec.response(f), rtol=1e-9)


def _band_limit(f: float, f1: float = 0.4, f2: float = 100.0) -> float:
    """|Hh Hl| of the 2nd-order Butterworth band limits, closed form."""
    return (f / f1) ** 2 / np.sqrt(1 + (f / f1) ** 4) / np.sqrt(1 + (f / f2) ** 4)


def test_wj_and_wc_asymptotes() -> None:
    # No table rows are pinned for Wc and Wj (not known reliably here); their structure is
    # checked against closed forms with the band limits divided out.
    # Wj is the upward step alone: (f5/f6)^2 far below f5, 1 far above f6.
    wj = weighting("Wj")
    assert wj.magnitude(0.1) / _band_limit(0.1) == pytest.approx((3.75 / 5.32) ** 2, rel=2e-3)
    assert wj.magnitude(2000.0) / _band_limit(2000.0) == pytest.approx(1.0, rel=2e-3)
    # Wc: transition step with f3 = f4 = 8 Hz: 1 far below, f4^2 / (f3 f) far above.
    wc = weighting("Wc")
    assert wc.magnitude(0.1) / _band_limit(0.1) == pytest.approx(1.0, rel=2e-3)
    assert wc.magnitude(2000.0) / _band_limit(2000.0) == pytest.approx(8.0 / 2000.0, rel=1e-2)


def test_unknown_weighting_lists_names() -> None:
    with pytest.raises(ParameterError, match=r"unknown ISO 2631-1 weighting 'Wz'.*Wd, We, Wj"):
        weighting("Wz")


@pytest.mark.parametrize("fs", [200.0, 500.0, 1000.0])
@pytest.mark.parametrize("name", list(WEIGHTINGS))
def test_digital_response_matches_analogue(name: str, fs: float) -> None:
    # Tolerance 1 % below min(0.4 fs, f2): the bilinear transform pre-warped per stage at an
    # internal rate >= 16 f2 (module docstring); measured worst case 0.82 %.
    dig = digital_weighting(name, fs)
    spec = dig.spec
    f = np.logspace(-1, np.log10(min(0.4 * fs, spec.f2_hz)), 200)
    err = np.abs(dig.frequency_response(f)) / spec.magnitude(f) - 1.0
    assert np.max(np.abs(err)) < 0.01


def test_200hz_log_keeps_the_lowpass_and_oversamples() -> None:
    dig = digital_weighting("Wk", 200.0)
    assert dig.oversample == 8
    assert dig.internal_rate_hz == 1600.0
    assert dig.sos.shape == (4, 6)  # high-pass, low-pass, transition, upward step
    # The low-pass stage is really there: at 80 Hz it contributes 1/sqrt(1 + 0.8^4) = 0.842,
    # so the digital filter must sit near the full analogue Wk, far from Wk without it.
    h80 = abs(dig.frequency_response([80.0])[0])
    wk80 = weighting("Wk").magnitude(80.0)
    assert h80 == pytest.approx(wk80, rel=0.01)
    assert h80 < 0.9 * wk80 / (1.0 / np.sqrt(1.0 + 0.8**4))


def test_too_small_oversample_is_refused() -> None:
    with pytest.raises(ParameterError, match=r"low-pass stage at 100 Hz.*larger oversample"):
        digital_weighting("Wk", 200.0, oversample=1)


@pytest.mark.parametrize("f0", [0.5, 1.0, 4.0, 6.3, 20.0, 63.0])
@pytest.mark.parametrize("method", ["iir", "fft"])
def test_weighted_rms_of_sine(f0: float, method: str) -> None:
    # a_w of A sin(2 pi f t) is |W(f)| A / sqrt(2). IIR tolerance 1 % (filter, interpolator);
    # the first and last 10 s are dropped so start-up transients do not count.
    fs, amp = 200.0, 1.7
    t = np.arange(0.0, 60.0, 1.0 / fs)
    x = amp * np.sin(2 * np.pi * f0 * t + 0.3)
    a_w = apply_weighting(x, fs, "Wk", method=method)[2000:-2000]  # type: ignore[arg-type]
    expected = weighting("Wk").magnitude(f0) * amp / np.sqrt(2.0)
    rtol = 1e-2 if method == "iir" else 1e-6
    assert np.sqrt(np.mean(a_w**2)) == pytest.approx(expected, rel=rtol)


def test_iir_and_fft_agree_on_noise() -> None:
    # Two implementations on band-limited noise (most power below 20 Hz): within 1 %.
    fs = 200.0
    rng = np.random.default_rng(3)
    b, a = signal.butter(4, 20.0, fs=fs)
    x = signal.lfilter(b, a, rng.standard_normal(int(120 * fs)))
    y_iir = apply_weighting(x, fs, "We", method="iir")[4000:-4000]
    y_fft = weight_fft(x, fs, "We")[4000:-4000]
    assert np.sqrt(np.mean(y_iir**2)) == pytest.approx(np.sqrt(np.mean(y_fft**2)), rel=1e-2)


def test_weighted_rms_equals_psd_integral() -> None:
    # Third route: a_w^2 = integral |W(f)|^2 G(f) df with the Welch PSD of the raw signal.
    from fieldkit.analysis.spectra import WelchSettings, welch_psd

    fs = 200.0
    rng = np.random.default_rng(11)
    b, a = signal.butter(2, [0.5, 15.0], btype="band", fs=fs)
    x = signal.lfilter(b, a, rng.standard_normal(int(300 * fs)))
    spec = welch_psd(x, fs, WelchSettings(segment_s=20.0))
    via_psd = np.sqrt(np.sum(weighting("Wk").magnitude(spec.f_hz) ** 2 * spec.psd) * spec.df_hz)
    res = comfort(x, fs, "Wk", method="fft")
    # 2 %: Welch leakage of the band edges and the variance of a 300 s estimate.
    assert res.rms_weighted == pytest.approx(via_psd, rel=2e-2)


def test_vdv_of_sine_closed_form() -> None:
    # int_0^T (A sin)^4 dt = 3/8 A^4 T over whole periods -> VDV = (3/8)^(1/4) A T^(1/4).
    fs, amp, dur = 200.0, 2.0, 8.0
    t = np.arange(0.0, dur, 1.0 / fs)
    x = amp * np.sin(2 * np.pi * 3.0 * t)
    assert vdv(x, fs) == pytest.approx((3 / 8) ** 0.25 * amp * dur**0.25, rel=1e-12)


def test_mtvv_of_burst_linear_and_exponential() -> None:
    # A 3 s burst of A sin at 5 Hz in 20 s of silence: any 1 s window inside it holds five
    # whole periods, so the linear running RMS peaks at exactly A / sqrt(2).
    fs, amp = 200.0, 1.3
    t = np.arange(0.0, 20.0, 1.0 / fs)
    x = np.where((t >= 8.0) & (t < 11.0), amp * np.sin(2 * np.pi * 5.0 * t), 0.0)
    assert mtvv(x, fs) == pytest.approx(amp / np.sqrt(2.0), rel=1e-12)
    run = running_rms(x, fs)
    assert run.size == x.size - 200 + 1
    assert run[0] == 0.0
    # Exponential (tau = 1 s): after 3 s the mean square reached 1 - exp(-3) of A^2/2, with a
    # ripple of the 10 Hz component of sin^2 of relative size ~ 1/(2 pi 10 tau): 2 %.
    expo = mtvv(x, fs, method="exponential")
    assert expo == pytest.approx(amp / np.sqrt(2.0) * np.sqrt(1 - np.exp(-3.0)), rel=0.02)
    # The same burst is what makes MTVV / a_w large: the ISO ratio flags it.
    res = comfort(x, fs, "Wk", detrend=False)
    assert res.mtvv_ratio > 1.5
    assert not res.basic_method_sufficient


def test_crest_factor_of_sine() -> None:
    t = np.arange(0.0, 4.0, 1.0 / 1000.0)
    assert crest_factor(np.sin(2 * np.pi * 2.0 * t)) == pytest.approx(np.sqrt(2.0), rel=1e-6)
    with pytest.raises(AnalysisError, match="identically zero"):
        crest_factor(np.zeros(10))


def test_comfort_result_on_steady_noise() -> None:
    fs = 200.0
    rng = np.random.default_rng(5)
    x = 0.5 + rng.standard_normal(int(60 * fs))  # a 0.5 m/s^2 offset, removed by detrend
    res = comfort(x, fs, "Wk", channel="body_acc", unit="m/s^2")
    assert res.weighting == "Wk"
    assert res.duration_s == pytest.approx(60.0)
    # Gaussian noise: crest factor ~ 4, VDV/(a_w T^1/4) = (E[x^4]/sigma^4)^(1/4) = 3^(1/4).
    assert res.vdv_ratio == pytest.approx(3**0.25, rel=0.03)
    assert res.basic_method_sufficient
    df = res.to_pandas()
    assert df.loc[0, "rms_w"] == res.rms_weighted
    assert df.attrs["units"]["vdv"] == "m/s^2*s^0.25"
    assert res.rms_unweighted == pytest.approx(1.0, rel=0.03)


def test_comfort_errors_name_the_channel() -> None:
    x = np.ones(400)
    x[17] = np.nan
    with pytest.raises(
        AnalysisError, match=r"body_acc: 1 NaN/inf sample\(s\), the first at index 17"
    ):
        comfort(x, 200.0, "Wk", channel="body_acc")
    with pytest.raises(AnalysisError, match="needs at least one 1 s window"):
        running_rms(np.ones(50), 200.0, name="roll_acc")
    with pytest.raises(ParameterError, match="unknown weighting method 'fir'"):
        apply_weighting(np.ones(400), 200.0, "Wk", method="fir")  # type: ignore[arg-type]
