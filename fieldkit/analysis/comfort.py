"""ISO 2631-1 whole-body vibration: frequency weightings, weighted RMS, VDV, MTVV, crest factor.

The weightings (Wk, Wd, We, Wc, Wj) are the standard's analogue filters of Annex A: band
limits, transition step and upward step, the upward step with unit gain at high frequency
as the standard's tables require. ``method="iir"`` runs them digitally at an oversampled
internal rate (f2 = 100 Hz lies at or near Nyquist of a 200 Hz or 1 kHz log);
``method="fft"`` applies the analogue response exactly on the record's spectrum. Metrics
follow §6: a_w and MTVV in the signal's unit (m/s^2, rad/s^2), VDV in unit * s^0.25.
Filters, the reading of the upward step and the digital design: ``docs/analysis.md``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import fft as sfft
from scipy import signal

from fieldkit.analysis._validate import as_signal, check_rate
from fieldkit.core.errors import AnalysisError, ParameterError, unknown_name

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_Q1 = 1.0 / math.sqrt(2.0)  # Butterworth band limits
INTERNAL_RATE_FACTOR = 16.0
"""The IIR runs at a rate of at least this many times f2 (``docs/analysis.md``)."""


@dataclass(frozen=True)
class _Stage:
    name: str
    b: tuple[float, ...]  # numerator, descending powers of s
    a: tuple[float, ...]  # denominator, descending powers of s
    f_char_hz: float  # where the bilinear transform is pre-warped


@dataclass(frozen=True)
class WeightingSpec:
    """Parameters of one ISO 2631-1 frequency weighting (Annex A, Table A.2) [Hz]."""

    name: str
    """Short name, e.g. ``"Wk"``."""
    description: str
    """Where the weighting applies."""
    f1_hz: float
    """High-pass corner of the band limit [Hz]."""
    f2_hz: float
    """Low-pass corner of the band limit [Hz]."""
    f3_hz: float | None = None
    """Transition-step zero [Hz] (``None``: no zero)."""
    f4_hz: float | None = None
    """Transition-step pole pair [Hz] (``None``: no transition step)."""
    q4: float | None = None
    """Quality factor of the transition-step poles."""
    f5_hz: float | None = None
    """Upward-step zeros [Hz] (``None``: no upward step)."""
    q5: float | None = None
    """Quality factor of the upward-step zeros."""
    f6_hz: float | None = None
    """Upward-step poles [Hz]."""
    q6: float | None = None
    """Quality factor of the upward-step poles."""

    def __post_init__(self) -> None:
        if not 0.0 < self.f1_hz < self.f2_hz:
            raise ParameterError(
                f"weighting {self.name}: need 0 < f1 < f2, got {self.f1_hz}, {self.f2_hz}"
            )
        if (self.f4_hz is None) != (self.q4 is None):
            raise ParameterError(f"weighting {self.name}: f4 and Q4 come together")
        step = (self.f5_hz, self.q5, self.f6_hz, self.q6)
        if any(v is None for v in step) and not all(v is None for v in step):
            raise ParameterError(f"weighting {self.name}: f5, Q5, f6, Q6 come together")

    def stages(self) -> list[_Stage]:
        """The analogue second-order sections, band limits first."""
        w1, w2 = 2 * math.pi * self.f1_hz, 2 * math.pi * self.f2_hz
        out = [
            _Stage("high-pass", (1.0, 0.0, 0.0), (1.0, w1 / _Q1, w1 * w1), self.f1_hz),
            _Stage("low-pass", (0.0, 0.0, w2 * w2), (1.0, w2 / _Q1, w2 * w2), self.f2_hz),
        ]
        if self.f4_hz is not None and self.q4 is not None:
            w4 = 2 * math.pi * self.f4_hz
            inv_w3 = 0.0 if self.f3_hz is None else 1.0 / (2 * math.pi * self.f3_hz)
            out.append(
                _Stage(
                    "transition",
                    (0.0, inv_w3, 1.0),
                    (1 / w4**2, 1 / (self.q4 * w4), 1.0),
                    self.f4_hz,
                )
            )
        if self.f5_hz is not None and self.f6_hz is not None and self.q5 and self.q6:
            w5, w6 = 2 * math.pi * self.f5_hz, 2 * math.pi * self.f6_hz
            out.append(
                _Stage(
                    "upward step",
                    (1.0, w5 / self.q5, w5 * w5),
                    (1.0, w6 / self.q6, w6 * w6),
                    math.sqrt(self.f5_hz * self.f6_hz),
                )
            )
        return out

    def analog_tf(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and denominator of W(s), descending powers of s [s = rad/s]."""
        b, a = np.array([1.0]), np.array([1.0])
        for st in self.stages():
            b, a = np.polymul(b, st.b), np.polymul(a, st.a)
        return np.trim_zeros(b, "f"), a

    def response(self, f_hz: ArrayLike) -> np.ndarray:
        """Complex analogue response W(j 2 pi f) at the frequencies ``f_hz`` [Hz]."""
        s = 2j * np.pi * np.asarray(f_hz, dtype=np.float64)
        out = np.ones_like(s)
        for st in self.stages():
            out = out * np.polyval(st.b, s) / np.polyval(st.a, s)
        return out

    def magnitude(self, f_hz: ArrayLike) -> np.ndarray:
        """|W(j 2 pi f)| (dimensionless) at the frequencies ``f_hz`` [Hz]."""
        return np.asarray(np.abs(self.response(f_hz)), dtype=np.float64)


WEIGHTINGS: dict[str, WeightingSpec] = {
    w.name: w
    for w in (
        WeightingSpec(
            "Wk",
            "vertical (z) on seat, standing, recumbent",
            0.4,
            100.0,
            12.5,
            12.5,
            0.63,
            2.37,
            0.91,
            3.35,
            0.91,
        ),
        WeightingSpec(
            "Wd", "horizontal (x, y) on seat, standing, recumbent", 0.4, 100.0, 2.0, 2.0, 0.63
        ),
        WeightingSpec("We", "rotational (roll, pitch, yaw) on seat", 0.4, 100.0, 1.0, 1.0, 0.63),
        WeightingSpec("Wc", "seat-back, fore-and-aft (x)", 0.4, 100.0, 8.0, 8.0, 0.63),
        WeightingSpec(
            "Wj",
            "vertical under the head, recumbent",
            0.4,
            100.0,
            None,
            None,
            None,
            3.75,
            0.91,
            5.32,
            0.91,
        ),
    )
}
"""ISO 2631-1 Table A.2 weightings by name. fieldkit uses Wk on body (vertical)
acceleration and We on pitch and roll angular acceleration."""


def weighting(name: str | WeightingSpec) -> WeightingSpec:
    """Look a weighting up by name (``"Wk"``, ``"Wd"``, ``"We"``, ``"Wc"``, ``"Wj"``)."""
    if isinstance(name, WeightingSpec):
        return name
    for key, spec in WEIGHTINGS.items():
        if key.lower() == str(name).lower():
            return spec
    raise unknown_name("ISO 2631-1 weighting", str(name), list(WEIGHTINGS))


@dataclass(frozen=True, eq=False)
class DigitalWeighting:
    """A weighting as a causal IIR filter for one sample rate (``docs/analysis.md``)."""

    spec: WeightingSpec
    fs_hz: float
    """Sample rate of the signals it filters [Hz]."""
    oversample: int
    """Internal rate factor m: the filter runs at ``m * fs_hz``."""
    sos: np.ndarray
    """Second-order sections at the internal rate ``m * fs_hz``."""

    @property
    def internal_rate_hz(self) -> float:
        """Rate the IIR sections run at [Hz]."""
        return self.fs_hz * self.oversample

    def apply(self, x: ArrayLike, *, name: str = "signal") -> np.ndarray:
        """Filter ``x`` (sampled at :attr:`fs_hz`), zero initial state; same length and unit."""
        arr = as_signal(x, name)
        m = self.oversample
        up = signal.resample_poly(arr, m, 1) if m > 1 else arr
        y = signal.sosfilt(self.sos, up)
        return np.asarray(y[::m], dtype=np.float64)

    def frequency_response(self, f_hz: ArrayLike) -> np.ndarray:
        """Complex response of the IIR sections at ``f_hz`` [Hz] (interpolator not included)."""
        f = np.asarray(f_hz, dtype=np.float64)
        _, h = signal.sosfreqz(self.sos, worN=f, fs=self.internal_rate_hz)
        return np.asarray(h)


def digital_weighting(
    spec: str | WeightingSpec, fs_hz: float, *, oversample: int | None = None
) -> DigitalWeighting:
    """Design the digital filter of a weighting for the sample rate ``fs_hz`` [Hz].

    Parameters
    ----------
    spec
        Weighting name or :class:`WeightingSpec`.
    fs_hz
        Sample rate of the signals [Hz].
    oversample
        Internal rate factor m; default: the smallest m with ``m fs >= 16 f2``.
    """
    w = weighting(spec)
    fs = check_rate(fs_hz, f"weighting {w.name}")
    m = oversample or max(1, math.ceil(INTERNAL_RATE_FACTOR * w.f2_hz / fs - 1e-9))
    if m < 1:
        raise ParameterError(f"oversample must be >= 1, got {oversample!r}")
    d = _designed(w, fs, m)
    return DigitalWeighting(d.spec, d.fs_hz, d.oversample, d.sos.copy())


@functools.lru_cache(maxsize=64)
def _designed(w: WeightingSpec, fs: float, m: int) -> DigitalWeighting:
    """:func:`digital_weighting`'s design, once per weighting, rate and oversample (every
    run of a campaign shares its rate; each caller gets its own copy of the sections)."""
    fs_int = fs * m
    sections = []
    for st in w.stages():
        if st.f_char_hz >= 0.49 * fs_int:  # only with an explicit small oversample
            raise ParameterError(
                f"weighting {w.name}: the {st.name} stage at {st.f_char_hz:g} Hz is above "
                f"0.49 x the internal rate {fs_int:g} Hz; use a larger oversample"
            )
        wc = 2 * math.pi * st.f_char_hz
        fs_warp = wc / (2.0 * math.tan(wc / (2.0 * fs_int)))  # pre-warp: exact at f_char
        bz, az = signal.bilinear(np.array(st.b), np.array(st.a), fs=fs_warp)
        sections.append(signal.tf2sos(bz, az))
    return DigitalWeighting(w, fs, m, np.vstack(sections))


def weight_fft(
    x: ArrayLike, fs_hz: float, spec: str | WeightingSpec, *, name: str = "signal"
) -> np.ndarray:
    """Apply the analogue weighting exactly in the frequency domain (non-causal at the ends).

    The record is zero-padded by 8 / f1 seconds (the high-pass impulse response has decayed
    by then) so the product of spectra is a linear, not circular, convolution.
    """
    w = weighting(spec)
    fs = check_rate(fs_hz, name)
    arr = as_signal(x, name)
    n = arr.size
    n_fft = sfft.next_fast_len(n + math.ceil(8.0 / w.f1_hz * fs), real=True)
    spec_x = sfft.rfft(arr, n_fft)
    f = sfft.rfftfreq(n_fft, 1.0 / fs)
    return np.asarray(sfft.irfft(spec_x * w.response(f), n_fft)[:n], dtype=np.float64)


def apply_weighting(
    x: ArrayLike,
    fs_hz: float,
    spec: str | WeightingSpec = "Wk",
    *,
    method: Literal["iir", "fft"] = "iir",
    name: str = "signal",
) -> np.ndarray:
    """Frequency-weighted signal a_w, same unit as ``x``.

    ``method="iir"`` is the causal filter of :func:`digital_weighting` (what a vibration
    meter does); ``"fft"`` is :func:`weight_fft`.
    """
    if method == "iir":
        return digital_weighting(spec, fs_hz).apply(x, name=name)
    if method == "fft":
        return weight_fft(x, fs_hz, spec, name=name)
    raise unknown_name("weighting method", str(method), ["iir", "fft"])


def running_rms(
    a_w: ArrayLike,
    fs_hz: float,
    *,
    window_s: float = 1.0,
    method: Literal["linear", "exponential"] = "linear",
    name: str = "signal",
) -> np.ndarray:
    """Running RMS of a weighted signal (ISO 2631-1 §6.3.2), same unit.

    ``"linear"``: RMS over the last ``window_s`` seconds, returned for every full window
    (length ``n - N + 1``, the first value ends at sample ``N - 1``, ``N = round(window_s fs)``).
    ``"exponential"``: ISO 2631-1 Eq. (3) with time constant ``window_s``, one value per
    sample, zero state before the record.
    """
    fs = check_rate(fs_hz, name)
    arr = as_signal(a_w, name)
    if not window_s > 0:
        raise ParameterError(f"running RMS window must be > 0 s, got {window_s!r}")
    sq = arr * arr
    if method == "linear":
        n = round(window_s * fs)
        if n < 1 or n > arr.size:
            raise AnalysisError(
                f"{name}: running RMS needs at least one {window_s:g} s window "
                f"({n} samples), the record has {arr.size} samples"
            )
        csum = np.concatenate(([0.0], np.cumsum(sq)))
        mean_sq = (csum[n:] - csum[:-n]) / n
        return np.asarray(np.sqrt(np.maximum(mean_sq, 0.0)), dtype=np.float64)
    if method == "exponential":
        decay = math.exp(-1.0 / (window_s * fs))
        mean_sq = signal.lfilter([1.0 - decay], [1.0, -decay], sq)
        return np.asarray(np.sqrt(np.maximum(mean_sq, 0.0)), dtype=np.float64)
    raise unknown_name("running RMS method", str(method), ["linear", "exponential"])


def mtvv(
    a_w: ArrayLike,
    fs_hz: float,
    *,
    window_s: float = 1.0,
    method: Literal["linear", "exponential"] = "linear",
    name: str = "signal",
) -> float:
    """Maximum transient vibration value: the largest running RMS (1 s by default), same unit."""
    return float(np.max(running_rms(a_w, fs_hz, window_s=window_s, method=method, name=name)))


def vdv(a_w: ArrayLike, fs_hz: float, *, name: str = "signal") -> float:
    """Vibration dose value ``(sum a_w^4 dt)^(1/4)`` [unit s^(1/4), e.g. m/s^1.75]."""
    fs = check_rate(fs_hz, name)
    arr = as_signal(a_w, name)
    return float((np.sum(arr**4) / fs) ** 0.25)  # (integral of a_w^4 dt)^(1/4)


def crest_factor(a_w: ArrayLike, *, name: str = "signal") -> float:
    """Crest factor ``max |a_w| / rms(a_w)`` (dimensionless)."""
    arr = as_signal(a_w, name)
    r = float(np.sqrt(np.mean(arr * arr)))
    if r == 0.0:
        raise AnalysisError(f"{name}: crest factor of an identically zero signal is undefined")
    return float(np.max(np.abs(arr))) / r


@dataclass(frozen=True, eq=False)
class ComfortResult:
    """ISO 2631-1 evaluation of one channel."""

    channel: str
    unit: str
    """Unit of the signal, e.g. ``m/s^2`` (VDV is in unit * s^0.25)."""
    weighting: str
    method: str
    """``"iir"`` or ``"fft"``."""
    fs_hz: float
    weighted: np.ndarray
    """The weighted signal a_w [unit]."""
    running: np.ndarray
    """Running RMS [unit] (see :func:`running_rms`)."""
    running_method: str
    rms_weighted: float
    """Frequency-weighted RMS a_w [unit]."""
    rms_unweighted: float
    """RMS of the (detrended) unweighted signal [unit]."""
    vdv: float
    """Vibration dose value [unit s^0.25]."""
    mtvv: float
    """Maximum transient vibration value [unit]."""
    crest_factor: float
    """max |a_w| / a_w."""

    @property
    def duration_s(self) -> float:
        """Length of the record [s]."""
        return self.weighted.size / self.fs_hz

    @property
    def mtvv_ratio(self) -> float:
        """MTVV / a_w (ISO 2631-1 Eq. 5: above 1.5 the basic method underestimates)."""
        return self.mtvv / self.rms_weighted if self.rms_weighted > 0 else math.inf

    @property
    def vdv_ratio(self) -> float:
        """VDV / (a_w T^(1/4)) (ISO 2631-1 Eq. 6: above 1.75 the basic method underestimates)."""
        denom = self.rms_weighted * self.duration_s**0.25
        return self.vdv / denom if denom > 0 else math.inf

    @property
    def basic_method_sufficient(self) -> bool:
        """True when ISO 2631-1 §6.3.1's ratios stay within 1.5 (MTVV) and 1.75 (VDV)."""
        return self.mtvv_ratio <= 1.5 and self.vdv_ratio <= 1.75

    def to_pandas(self) -> pd.DataFrame:
        """One row: channel, weighting, rms_w, vdv, mtvv, crest_factor and the two ratios."""
        row = {
            "channel": self.channel,
            "weighting": self.weighting,
            "rms": self.rms_unweighted,
            "rms_w": self.rms_weighted,
            "vdv": self.vdv,
            "mtvv": self.mtvv,
            "crest_factor": self.crest_factor,
            "mtvv_ratio": self.mtvv_ratio,
            "vdv_ratio": self.vdv_ratio,
            "duration_s": self.duration_s,
        }
        df = pd.DataFrame([row])
        u = self.unit
        df.attrs["units"] = {
            "rms": u,
            "rms_w": u,
            "vdv": f"{u}*s^0.25",
            "mtvv": u,
            "duration_s": "s",
        }
        return df

    def plot(self) -> Figure:
        """The weighted signal and its running RMS against time."""
        import matplotlib.pyplot as plt

        from fieldkit.core.units import axis_label

        fig, ax = plt.subplots()
        t = np.arange(self.weighted.size) / self.fs_hz
        ax.plot(t, self.weighted, lw=0.6, label=f"{self.weighting}-weighted")
        t_run = t[t.size - self.running.size :]
        ax.plot(t_run, self.running, lw=1.2, label=f"running RMS ({self.running_method})")
        ax.axhline(
            self.rms_weighted, ls="--", lw=0.8, color="k", label=f"a_w = {self.rms_weighted:.3g}"
        )
        ax.set_xlabel(axis_label("Time", "s"))
        ax.set_ylabel(axis_label(f"{self.channel} ({self.weighting})", self.unit))
        ax.legend(loc="upper right")
        return fig


def comfort(
    x: ArrayLike,
    fs_hz: float,
    spec: str | WeightingSpec = "Wk",
    *,
    method: Literal["iir", "fft"] = "iir",
    running: Literal["linear", "exponential"] = "linear",
    detrend: bool = True,
    channel: str = "",
    unit: str = "",
) -> ComfortResult:
    """ISO 2631-1 evaluation of a signal: a_w, VDV, MTVV (1 s), crest factor.

    Parameters
    ----------
    x
        Acceleration [m/s^2] (Wk, Wd, Wc, Wj) or angular acceleration [rad/s^2] (We).
    fs_hz
        Sample rate [Hz].
    spec
        Weighting name or :class:`WeightingSpec`.
    method
        ``"iir"`` (causal digital filter) or ``"fft"`` (analogue-exact); see ``docs/analysis.md``.
    running
        Running-RMS integration for MTVV: ``"linear"`` 1 s window or ``"exponential"``.
    detrend
        Remove the mean first, so a sensor offset does not start a high-pass transient.
    channel, unit
        Name and unit of the signal for the result and error messages.
    """
    name = channel or "signal"
    fs = check_rate(fs_hz, name)
    arr = as_signal(x, name, min_len=2)
    if detrend:
        arr = arr - arr.mean()
    spec_w = weighting(spec)
    a_w = apply_weighting(arr, fs, spec_w, method=method, name=name)
    run = running_rms(a_w, fs, method=running, name=name)
    return ComfortResult(
        channel=channel,
        unit=unit,
        weighting=spec_w.name,
        method=method,
        fs_hz=fs,
        weighted=a_w,
        running=run,
        running_method=running,
        rms_weighted=float(np.sqrt(np.mean(a_w * a_w))),
        rms_unweighted=float(np.sqrt(np.mean(arr * arr))),
        vdv=vdv(a_w, fs, name=name),
        mtvv=float(np.max(run)),
        crest_factor=crest_factor(a_w, name=name),
    )
