"""RMS, peak-to-peak and improvement rate against closed forms and the paper's tables."""

from __future__ import annotations

import numpy as np
import pytest

from fieldkit.analysis.metrics import improvement_rate, ptp, relative_change, rms, select_window
from fieldkit.core.errors import AnalysisError


def test_rms_of_sine_closed_form() -> None:
    # A sin over whole periods: A / sqrt(2) (the discrete identity is exact to rounding).
    fs, amp = 1000.0, 3.0
    t = np.arange(0.0, 5.0, 1.0 / fs)
    x = amp * np.sin(2 * np.pi * 2.0 * t + 0.7)
    assert rms(x) == pytest.approx(amp / np.sqrt(2.0), rel=1e-12)


def test_rms_about_zero_versus_detrended() -> None:
    # c + A sin: RMS about zero is sqrt(c^2 + A^2/2); detrended it is A / sqrt(2).
    t = np.arange(0.0, 2.0, 1e-3)
    x = 0.4 + 1.2 * np.sin(2 * np.pi * 5.0 * t)
    assert rms(x) == pytest.approx(np.sqrt(0.4**2 + 1.2**2 / 2), rel=1e-12)
    assert rms(x, detrend=True) == pytest.approx(1.2 / np.sqrt(2.0), rel=1e-12)


def test_ptp_over_first_10_s_as_table_3() -> None:
    # 20 s record whose largest swing comes after 10 s: Table 3's window must exclude it.
    t = np.arange(0.0, 20.0, 1e-3)
    x = np.sin(2 * np.pi * t) + np.where(t >= 12.0, 5.0 * np.sin(2 * np.pi * t), 0.0)
    assert ptp(x, t_s=t, window_s=(0.0, 10.0)) == pytest.approx(2.0, abs=1e-9)
    assert ptp(x) == pytest.approx(12.0, abs=1e-9)


def test_window_is_half_open() -> None:
    t = np.arange(0.0, 3.0, 0.5)  # 0, 0.5, ..., 2.5
    x = np.arange(t.size, dtype=float)
    np.testing.assert_array_equal(select_window(x, t, (0.5, 2.0)), [1.0, 2.0, 3.0])


def test_improvement_rate_sign_and_paper_values() -> None:
    # Table 6: (1.831 - 1.496) / 1.831 = 18.3 %; Table 4 roll: (0.430 - 0.091) / 0.430 = 78.8 %.
    assert improvement_rate(1.831, 1.496) == pytest.approx(18.3, abs=0.05)
    assert improvement_rate(0.430, 0.091) == pytest.approx(78.8, abs=0.05)
    assert improvement_rate(2.0, 2.5) < 0.0  # worse than passive: negative
    # Table 3 prints the relative change: 7.737 -> 6.188 is "-20.0 %".
    assert relative_change(7.737, 6.188) == pytest.approx(-20.0, abs=0.05)


def test_errors_name_the_channel_and_window() -> None:
    t = np.arange(0.0, 1.0, 0.1)
    with pytest.raises(AnalysisError, match=r"pitch_acc: no samples in the window \[5, 6\) s"):
        rms(np.ones(10), t_s=t, window_s=(5.0, 6.0), name="pitch_acc")
    with pytest.raises(AnalysisError, match="window was given without the time stamps"):
        ptp(np.ones(10), window_s=(0.0, 1.0), name="roll_acc")
    with pytest.raises(AnalysisError, match="passive \\(baseline\\) metric must be > 0"):
        improvement_rate(0.0, 1.0)
    with pytest.raises(AnalysisError, match="body_acc: 10 samples but 9 time stamps"):
        select_window(np.ones(10), t[:9], (0.0, 1.0), name="body_acc")
