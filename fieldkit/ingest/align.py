"""Clock alignment of a run's secondary files against its reference clock.

Each logger of a run has its own clock. A secondary file's clock is modelled, over one run,
as linear in the reference clock:

``t_file = t_ref + offset_s + drift * (t_ref - anchor)``, ``drift = drift_ppm * 1e-6``,

with ``anchor`` [ns] the first sample of the reference (so ``offset_s`` is the clock
difference at the reference's start). :meth:`ClockFit.to_reference_ns` inverts it.

Three methods give a :class:`ClockFit` with the standard errors of offset and drift (from
the fit's residuals) and a quality (``"good"``, ``"poor"``, ``"failed"`` with the reason):

* :func:`align_xcorr`: the IMU's vertical acceleration against the mean of the strut
  accelerometers, band-passed and cross-correlated in windows over the run (sub-sample
  peak of the upsampled cross-correlation), offsets per window fitted by a robust line.
  The known sensor filters (the IMU's internal low-pass, the strut accelerometers') are
  removed from the cross-spectrum's phase, so the estimate is the clock offset, not clock
  plus filter delay.
* :func:`align_sync`: the rising edges of a reference channel carrying the GNSS PPS against
  the times of the messages that follow each PPS in the other file (the CAN ``GnssTime``
  frames, paired by the GPS second they carry).
* :func:`trusted`: a common clock, nothing estimated.

The rules and the measured errors: ``docs/alignment.md``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from fieldkit.core.run import QualityFlag

GRID_RATE_HZ = 200.0
"""Rate both signals are put on before cross-correlation [Hz] (the IMU's rate)."""
BAND_HZ = (0.3, 15.0)
"""Pass band of the zero-phase band-pass both signals get [Hz]: above drift and tilt,
below the IMU's internal filter, where body and strut accelerations agree."""
WINDOW_S = 5.0
"""Length of one cross-correlation window [s]; windows overlap by half."""
SEARCH_S = 0.25
"""Search range of a window's lag about the coarse offset [s]."""
MAX_OFFSET_S = 10.0
"""Largest clock offset the coarse search looks for [s]."""
UPSAMPLE = 20
"""Upsampling of the windowed cross-correlation (0.25 ms steps at 200 Hz)."""
MAX_GRID_PER_SAMPLE = 20
"""Most grid points per sample a signal may span; more is stamps spread far beyond what
the samples support (refused before any grid is allocated)."""
MIN_CORRELATION = 0.5
"""Smallest normalised correlation of the coarse peak and of a usable window."""
POOR_CORRELATION = 0.8
"""Median window correlation below which the fit is only ``"poor"``."""
AMBIGUITY_RATIO = 0.9
"""A second coarse peak (0.1 s or more from the first) this high relative to it makes the
offset ambiguous."""
MIN_POINTS = 3
"""Fewest windows (or pulses) a drift is fitted from."""
MAX_RESIDUAL_S = 2e-3
"""Largest RMS residual of the linear clock fit [s]; more is no linear clock."""
GOOD_OFFSET_SIGMA_S = 5e-4
"""Offset standard error up to which a fit is ``"good"`` [s]: a tenth of the 200 Hz
analysis grid's period."""
MAX_OFFSET_SIGMA_S = 1e-3
"""Offset standard error beyond which a fit has failed [s]."""
GOOD_DRIFT_SIGMA_PPM = 5.0
"""Drift standard error up to which a fit is ``"good"`` [ppm]."""
OUTLIER_SIGMAS = 4.0
"""Points farther than this many robust sigmas from the line are dropped before the refit."""
PPS_PERIOD_S = 1.0
"""Period of the GNSS PPS [s]."""
GPS_EPOCH_UNIX_S = 315_964_800
"""The GPS epoch (1980-01-06 00:00:00 UTC) in Unix seconds."""
GPS_LEAP_SECONDS = 18
"""GPS minus UTC [s] (since 2017-01-01)."""
SECONDS_PER_WEEK = 604_800


@dataclass(frozen=True)
class SensorFilter:
    """A sensor's digital Butterworth low-pass, whose phase alignment removes."""

    order: int
    """Filter order."""
    cutoff_hz: float
    """Corner frequency [Hz]."""
    rate_hz: float
    """Rate the filter runs at [Hz]."""

    def phase(self, f_hz: NDArray[np.float64]) -> NDArray[np.float64]:
        """Phase of the filter's response at ``f_hz`` [rad]."""
        b, a = signal.butter(self.order, self.cutoff_hz, fs=self.rate_hz)
        _, h = signal.freqz(b, a, worN=np.asarray(f_hz, dtype=np.float64), fs=self.rate_hz)
        return np.asarray(np.unwrap(np.angle(h)), dtype=np.float64)

    def group_delay_s(self) -> float:
        """Group delay near DC [s] (for the docs; the phase itself is removed)."""
        f = np.array([0.1, 0.2])
        p = self.phase(f)
        return float(-(p[1] - p[0]) / (2 * math.pi * (f[1] - f[0])))


@dataclass(frozen=True)
class ClockFit:
    """A secondary file's clock against the reference (model: the module docstring)."""

    file: str
    """The secondary file."""
    method: str
    """``"xcorr"``, ``"sync"`` or ``"trusted"``."""
    offset_s: float
    """File clock minus reference clock at ``anchor_ns`` [s]."""
    offset_sigma_s: float
    """Standard error of ``offset_s`` [s]."""
    drift_ppm: float
    """Rate of the file clock against the reference, minus one [ppm]."""
    drift_sigma_ppm: float
    """Standard error of ``drift_ppm`` [ppm]."""
    quality: str
    """``"good"``, ``"poor"`` (usable with care) or ``"failed"`` (no trustworthy alignment)."""
    reason: str = ""
    """Why the quality is not ``"good"``."""
    anchor_ns: int = 0
    """Reference time the offset refers to [ns]."""
    n_points: int = 0
    """Windows or pulses the fit used."""
    residual_rms_s: float = 0.0
    """RMS residual of the linear fit [s]."""
    correlation: float = float("nan")
    """Median normalised correlation of the windows (``"xcorr"``) [-]."""

    @property
    def usable(self) -> bool:
        """Not ``"failed"``."""
        return self.quality != "failed"

    def to_reference_ns(self, t_file_ns: ArrayLike) -> NDArray[np.int64]:
        """Times of the file's clock on the reference clock [ns] (rounded)."""
        t = np.asarray(t_file_ns, dtype=np.int64)
        if self.method == "trusted" or not self.usable:
            return t.copy()
        d = (t - np.int64(self.anchor_ns)).astype(np.float64) - self.offset_s * 1e9
        return np.int64(self.anchor_ns) + np.rint(d / (1.0 + self.drift_ppm * 1e-6)).astype(
            np.int64
        )

    def as_dict(self) -> dict[str, Any]:
        """The record kept in the run's ``extra["alignment"]`` (units in the keys; None for
        what a failed fit did not estimate)."""
        return {
            "method": self.method,
            "offset_s": _finite(self.offset_s),
            "offset_sigma_s": _finite(self.offset_sigma_s),
            "drift_ppm": _finite(self.drift_ppm),
            "drift_sigma_ppm": _finite(self.drift_sigma_ppm),
            "quality": self.quality,
            "reason": self.reason,
            "anchor_ns": self.anchor_ns,
            "n_points": self.n_points,
            "residual_rms_s": _finite(self.residual_rms_s),
            "correlation": _finite(self.correlation),
        }

    def flag(self) -> QualityFlag | None:
        """An ``alignment`` quality flag: ``error`` when failed, ``warning`` when poor."""
        if self.quality == "good":
            return None
        severity = "error" if self.quality == "failed" else "warning"
        what = "no trustworthy clock alignment" if severity == "error" else "poor alignment"
        return QualityFlag(
            "alignment", self.file, f"{self.file}: {what} ({self.method}): {self.reason}", severity
        )


def _finite(x: float) -> float | None:
    """``x``, or None when it is not finite (JSON has no NaN)."""
    return x if math.isfinite(x) else None


def failed(file: str, method: str, reason: str, anchor_ns: int = 0) -> ClockFit:
    """A :class:`ClockFit` that found no alignment, with the reason."""
    nan = float("nan")
    return ClockFit(file, method, nan, nan, nan, nan, "failed", reason, anchor_ns)


def trusted(file: str, anchor_ns: int = 0) -> ClockFit:
    """A file on the reference clock itself (a common clock): nothing estimated."""
    return ClockFit(file, "trusted", 0.0, 0.0, 0.0, 0.0, "good", "", anchor_ns)


@dataclass(frozen=True)
class LineFit:
    """A robust straight line ``y = a + b (x - x0)`` with standard errors."""

    a: float
    b: float
    sigma_a: float
    sigma_b: float
    residual_rms: float
    n: int


def robust_line(x: NDArray[np.float64], y: NDArray[np.float64]) -> LineFit:
    """Least-squares line through ``(x, y)`` after dropping points farther than
    :data:`OUTLIER_SIGMAS` robust sigmas (1.4826 MAD) from a first fit; standard errors from
    the residuals of the kept points (``x`` measured from 0)."""
    keep = np.ones(x.size, dtype=bool)
    for _ in range(3):
        fit = _ols(x[keep], y[keep])
        r = y - (fit.a + fit.b * x)
        centre = float(np.median(r[keep]))
        mad = 1.4826 * float(np.median(np.abs(r[keep] - centre)))
        new = np.abs(r - centre) <= OUTLIER_SIGMAS * max(mad, 1e-12)
        if new.sum() < max(3, keep.sum() // 2) or np.array_equal(new, keep):
            break
        keep = new
    return _ols(x[keep], y[keep])


def _ols(x: NDArray[np.float64], y: NDArray[np.float64]) -> LineFit:
    n = x.size
    xm = float(np.mean(x))
    sxx = float(np.sum((x - xm) ** 2))
    b = float(np.sum((x - xm) * (y - np.mean(y))) / sxx) if sxx > 0 else 0.0
    a = float(np.mean(y) - b * xm)
    r = y - (a + b * x)
    dof = max(n - 2, 1)
    s2 = float(np.sum(r**2) / dof)
    sigma_b = math.sqrt(s2 / sxx) if sxx > 0 else math.inf
    sigma_a = math.sqrt(s2 * (1.0 / n + xm**2 / sxx)) if sxx > 0 else math.inf
    return LineFit(a, b, sigma_a, sigma_b, float(np.sqrt(np.mean(r**2))), n)


def _grade(
    file: str,
    method: str,
    line: LineFit,
    anchor_ns: int,
    *,
    correlation: float = float("nan"),
    extra_reason: str = "",
) -> ClockFit:
    """A :class:`ClockFit` from the line ``offset [s] = a + b (t_ref - anchor) [s]``, graded."""
    fit = ClockFit(
        file,
        method,
        line.a,
        line.sigma_a,
        line.b * 1e6,
        line.sigma_b * 1e6,
        "good",
        "",
        anchor_ns,
        line.n,
        line.residual_rms,
        correlation,
    )
    problems: list[str] = []
    if line.residual_rms > MAX_RESIDUAL_S:
        problems.append(
            f"residuals of the linear clock fit {line.residual_rms * 1e3:.3g} ms RMS exceed "
            f"{MAX_RESIDUAL_S * 1e3:g} ms"
        )
    if not line.sigma_a <= MAX_OFFSET_SIGMA_S:
        problems.append(
            f"offset uncertainty {line.sigma_a * 1e3:.3g} ms exceeds "
            f"{MAX_OFFSET_SIGMA_S * 1e3:g} ms"
        )
    if problems:
        return ClockFit(**{**fit.__dict__, "quality": "failed", "reason": "; ".join(problems)})
    poor: list[str] = [extra_reason] if extra_reason else []
    if line.sigma_a > GOOD_OFFSET_SIGMA_S:
        poor.append(f"offset uncertainty {line.sigma_a * 1e3:.3g} ms")
    if line.sigma_b * 1e6 > GOOD_DRIFT_SIGMA_PPM:
        poor.append(f"drift uncertainty {line.sigma_b * 1e6:.3g} ppm")
    if poor:
        return ClockFit(**{**fit.__dict__, "quality": "poor", "reason": "; ".join(poor)})
    return fit


# --- cross-correlation ------------------------------------------------------------------
def _bandpass(
    t_ns: NDArray[np.int64], x: NDArray[np.float64], band_hz: tuple[float, float]
) -> NDArray[np.float64]:
    """Zero-phase band-pass of a uniformly sampled signal at its own rate."""
    step_s = float(np.median(np.diff(t_ns))) * 1e-9
    fs = 1.0 / step_s
    hi = min(band_hz[1], 0.45 * fs)
    sos = signal.butter(4, [band_hz[0], hi], btype="bandpass", fs=fs, output="sos")
    padlen = min(x.size - 1, 3 * round(fs / band_hz[0]))
    return np.asarray(signal.sosfiltfilt(sos, x - np.mean(x), padlen=padlen), dtype=np.float64)


def _clean(t_ns: ArrayLike, x: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    t = np.asarray(t_ns, dtype=np.int64)
    v = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(v)
    t, v = t[ok], v[ok]
    order = np.argsort(t, kind="stable")
    t, v = t[order], v[order]
    keep = np.ones(t.size, dtype=bool)
    keep[1:] = np.diff(t) > 0
    return t[keep], v[keep]


def _normalised_xcorr(
    a: NDArray[np.float64], b: NDArray[np.float64], max_lag: int
) -> NDArray[np.float64]:
    """``c[k] = sum b[n + k] a[n] / (|a| |b|)`` for ``k = -max_lag..max_lag`` (FFT)."""
    n = a.size + b.size + 2 * max_lag  # no wrap-around within +-max_lag
    size = 1 << (n - 1).bit_length()
    c = np.fft.irfft(np.fft.rfft(b, size) * np.conj(np.fft.rfft(a, size)), size)
    lags = np.concatenate([c[size - max_lag :], c[: max_lag + 1]])
    den = float(np.linalg.norm(a) * np.linalg.norm(b))
    return np.asarray(lags / den if den > 0 else lags * 0.0, dtype=np.float64)


def align_xcorr(
    ref_t_ns: ArrayLike,
    ref_x: ArrayLike,
    file_t_ns: ArrayLike,
    file_y: ArrayLike,
    *,
    file: str,
    ref_filter: SensorFilter | None = None,
    file_filter: SensorFilter | None = None,
    band_hz: tuple[float, float] = BAND_HZ,
    window_s: float = WINDOW_S,
    max_offset_s: float = MAX_OFFSET_S,
    anchor_ns: int | None = None,
) -> ClockFit:
    """Offset and drift of a file's clock from a signal both clocks sampled.

    Parameters
    ----------
    ref_t_ns, ref_x
        The reference signal (mean strut acceleration [m/s^2]) on the reference clock [ns].
    file_t_ns, file_y
        The same motion seen by the file (the IMU's vertical specific force [m/s^2]) on
        the file's clock [ns].
    file
        Name of the file, for the fit and its reasons.
    ref_filter, file_filter
        The sensors' known low-passes; their phase is removed from each window's
        cross-spectrum (None: no filter known, its delay stays in the estimate).
    band_hz
        Pass band of the zero-phase band-pass both signals get [Hz].
    window_s
        Window length [s]; windows overlap by half.
    max_offset_s
        Largest offset searched [s].
    anchor_ns
        The reference time the offset refers to [ns]; None: the reference signal's first
        sample.
    """
    tr, xr = _clean(ref_t_ns, ref_x)
    tf, yf = _clean(file_t_ns, file_y)
    anchor = anchor_ns if anchor_ns is not None else int(tr[0]) if tr.size else 0
    if tr.size < 16 or tf.size < 16:
        return failed(file, "xcorr", "too few samples to correlate", anchor)
    dt_ns = round(1e9 / GRID_RATE_HZ)
    for what, t in (("reference", tr), ("file", tf)):
        if (int(t[-1]) - int(t[0])) // dt_ns > MAX_GRID_PER_SAMPLE * t.size:
            return failed(
                file,
                "xcorr",
                f"the {what}'s stamps spread far beyond its {t.size} samples; not correlated",
                anchor,
            )
    if int(tf[0]) - int(tr[-1]) > max_offset_s * 1e9 or int(tr[0]) - int(tf[-1]) > (
        max_offset_s * 1e9
    ):
        return failed(
            file,
            "xcorr",
            f"the file's and the reference's times do not overlap within {max_offset_s:g} s",
            anchor,
        )
    xr = _bandpass(tr, xr, band_hz)
    yf = _bandpass(tf, yf, band_hz)
    if not np.std(xr) > 1e-9:
        return failed(file, "xcorr", "the reference signal is flat (nothing to correlate)", anchor)
    if not np.std(yf) > 1e-9:
        return failed(file, "xcorr", "the file's signal is flat (nothing to correlate)", anchor)
    dt = 1.0 / GRID_RATE_HZ
    ref_grid = np.arange(tr[0], tr[-1], dt_ns, dtype=np.int64)
    r = np.interp((ref_grid - anchor).astype(np.float64), (tr - anchor).astype(np.float64), xr)
    file_grid = np.arange(tf[0], tf[-1], dt_ns, dtype=np.int64)
    y = np.interp((file_grid - anchor).astype(np.float64), (tf - anchor).astype(np.float64), yf)

    # coarse: the whole overlap, lags up to max_offset_s
    start_diff_s = float(file_grid[0] - ref_grid[0]) * 1e-9  # file start - ref start
    base = round(start_diff_s / dt)
    max_lag = round(max_offset_s / dt) + abs(base)
    cc = _normalised_xcorr(r, y, max_lag)
    # a peak at index shift k means file clock - ref clock = k dt + start_diff_s
    lags_s = np.arange(-max_lag, max_lag + 1) * dt + start_diff_s
    inside = np.abs(lags_s) <= max_offset_s
    cc = np.where(inside, cc, -np.inf)
    k0 = int(np.argmax(cc))
    peak = float(cc[k0])
    # the overlap shrinks with the lag; the normalisation above is over all samples
    if not peak >= MIN_CORRELATION * 0.5:
        return failed(
            file,
            "xcorr",
            f"low correlation: the best normalised cross-correlation is {peak:.2f} "
            f"(at least {MIN_CORRELATION * 0.5:g} needed); the signals do not show the same motion",
            anchor,
        )
    far = np.abs(np.arange(cc.size) - k0) > round(0.1 / dt)
    second = float(np.max(np.where(far, cc, -np.inf)))
    if second > AMBIGUITY_RATIO * peak:
        return failed(
            file,
            "xcorr",
            f"ambiguous peak: a second cross-correlation peak of {second:.2f} against "
            f"{peak:.2f} at another lag",
            anchor,
        )
    lag0_s = float(lags_s[k0])

    # windows: sub-sample lag per window about the coarse offset
    n_win = round(window_s / dt)
    search = round(SEARCH_S / dt)
    centres: list[float] = []
    offsets: list[float] = []
    corrs: list[float] = []
    taper = signal.windows.hann(n_win)
    nfft = 2 * n_win
    f = np.asarray(np.fft.rfftfreq(nfft, dt), dtype=np.float64)
    phase = np.zeros(f.size)
    if file_filter is not None:
        phase += file_filter.phase(f)
    if ref_filter is not None:
        phase -= ref_filter.phase(f)
    correction = np.exp(-1j * phase)
    t_ref_s = (ref_grid - anchor).astype(np.float64) * 1e-9
    t_file_s = (file_grid - anchor).astype(np.float64) * 1e-9
    for start in range(0, r.size - n_win + 1, n_win // 2):
        seg_t = t_ref_s[start : start + n_win]
        a = r[start : start + n_win]
        want = seg_t + lag0_s
        if want[0] < t_file_s[0] or want[-1] > t_file_s[-1]:
            continue
        b = np.interp(want, t_file_s, y)
        aw, bw = a * taper, b * taper
        den = float(np.linalg.norm(aw) * np.linalg.norm(bw))
        if den <= 0:
            continue
        spec = np.fft.rfft(bw, nfft) * np.conj(np.fft.rfft(aw, nfft)) * correction
        up = np.fft.irfft(spec, nfft * UPSAMPLE) * UPSAMPLE / den
        m = search * UPSAMPLE
        win = np.concatenate([up[-m:], up[: m + 1]])
        k = int(np.argmax(win))
        c = float(win[k])
        if c < MIN_CORRELATION or k == 0 or k == win.size - 1:
            continue
        y0, y1, y2 = win[k - 1], win[k], win[k + 1]
        den2 = y0 - 2 * y1 + y2
        frac = 0.5 * (y0 - y2) / den2 if den2 != 0 else 0.0
        tau = (k - m + frac) * dt / UPSAMPLE
        centres.append(float(seg_t[n_win // 2]))
        offsets.append(lag0_s + tau)
        corrs.append(c)
    if len(offsets) < MIN_POINTS:
        return failed(
            file,
            "xcorr",
            f"{len(offsets)} windows of {window_s:g} s correlate (at least {MIN_POINTS} with "
            f"a correlation of {MIN_CORRELATION:g} needed)",
            anchor,
        )
    line = robust_line(np.asarray(centres), np.asarray(offsets))
    median_corr = float(np.median(corrs))
    poor = (
        f"median window correlation {median_corr:.2f} below {POOR_CORRELATION:g}"
        if median_corr < POOR_CORRELATION
        else ""
    )
    return _grade(file, "xcorr", line, anchor, correlation=median_corr, extra_reason=poor)


# --- sync pulses ------------------------------------------------------------------------
def pulse_edges(t_ns: ArrayLike, level: ArrayLike) -> NDArray[np.int64]:
    """Rising edges of a pulse channel [ns]: the first sample above the midpoint of its low
    and high levels, less half a sample period (the edge lies anywhere in the period before
    it: unbiased). A channel without two distinct levels has none."""
    t, v = _clean(t_ns, level)
    if t.size < 3:
        return np.zeros(0, dtype=np.int64)
    lo, hi = np.percentile(v, [1.0, 99.0])
    if not hi - lo > 1e-6 * max(1.0, abs(float(hi))):
        return np.zeros(0, dtype=np.int64)
    high = v > 0.5 * (lo + hi)
    rise = np.flatnonzero(high[1:] & ~high[:-1]) + 1
    half = np.int64(np.median(np.diff(t)) // 2)
    return np.asarray(t[rise] - half, dtype=np.int64)


def gps_seconds_to_unix_ns(week: ArrayLike, tow_s: ArrayLike) -> NDArray[np.int64]:
    """GPS week and time of week [s] as Unix time [ns] (GPS minus UTC =
    :data:`GPS_LEAP_SECONDS`)."""
    w = np.asarray(week, dtype=np.int64)
    s = np.rint(np.asarray(tow_s, dtype=np.float64)).astype(np.int64)
    unix_s = GPS_EPOCH_UNIX_S + w * SECONDS_PER_WEEK + s - GPS_LEAP_SECONDS
    return unix_s * np.int64(1_000_000_000)


def align_sync(
    edges_ns: ArrayLike,
    message_t_ns: ArrayLike,
    *,
    file: str,
    anchor_ns: int,
    message_second_ns: ArrayLike | None = None,
    latency_s: float = 0.0,
    period_s: float = PPS_PERIOD_S,
    edge_resolution_s: float = 0.0,
) -> ClockFit:
    """Offset and drift of a file's clock from sync pulses both files saw.

    Parameters
    ----------
    edges_ns
        Pulse edges on the reference clock [ns] (:func:`pulse_edges`).
    message_t_ns
        Times of the messages that follow each pulse, on the file's clock [ns].
    file
        Name of the file.
    anchor_ns
        The reference time the offset refers to [ns] (the reference's first sample).
    message_second_ns
        The pulse time each message names (the GNSS second of a ``GnssTime`` frame, as Unix
        time [ns], :func:`gps_seconds_to_unix_ns`). A message is paired with the edge within
        ``period_s / 2`` of it, which assumes the reference clock is within half a period of
        GNSS time; None pairs each message with the nearest edge after ``latency_s``,
        which is unambiguous only for offsets under half a period.
    latency_s
        Known delay from the pulse to its message [s], subtracted.
    period_s
        Pulse period [s].
    edge_resolution_s
        Sample period of the pulse channel [s]: an edge is known to within one sample,
        and as the pulses keep their phase to the samples that error is common to all of
        them; its standard deviation (``edge_resolution_s / sqrt(12)``) is added to the
        offset's in quadrature.
    """
    edges = np.sort(np.asarray(edges_ns, dtype=np.int64))
    msg = np.asarray(message_t_ns, dtype=np.int64)
    if edges.size < MIN_POINTS:
        return failed(
            file,
            "sync",
            f"{edges.size} sync pulses on the reference (at least {MIN_POINTS} needed)",
            anchor_ns,
        )
    if msg.size < MIN_POINTS:
        return failed(
            file,
            "sync",
            f"{msg.size} sync messages in the file (at least {MIN_POINTS} needed)",
            anchor_ns,
        )
    half = round(period_s * 0.5e9)
    if message_second_ns is not None:
        names = np.asarray(message_second_ns, dtype=np.int64)
        idx = np.clip(np.searchsorted(edges, names), 1, edges.size - 1)
        near = np.where(np.abs(edges[idx] - names) < np.abs(edges[idx - 1] - names), idx, idx - 1)
        ok = np.abs(edges[near] - names) < half
        pair_edge, pair_msg = edges[near[ok]], msg[ok]
    else:
        t = msg - round(latency_s * 1e9)
        idx = np.clip(np.searchsorted(edges, t), 1, edges.size - 1)
        near = np.where(np.abs(edges[idx] - t) < np.abs(edges[idx - 1] - t), idx, idx - 1)
        pair_edge, pair_msg = edges[near], msg
    if pair_edge.size < MIN_POINTS:
        return failed(
            file,
            "sync",
            f"{pair_edge.size} sync messages pair with a pulse (at least {MIN_POINTS} needed); "
            "is the reference clock within half a second of GNSS time?",
            anchor_ns,
        )
    x = (pair_edge - anchor_ns).astype(np.float64) * 1e-9
    off = (pair_msg - pair_edge).astype(np.float64) * 1e-9 - latency_s
    line = robust_line(x, off)
    sigma = math.hypot(line.sigma_a, edge_resolution_s / math.sqrt(12.0))
    return _grade(file, "sync", dataclasses.replace(line, sigma_a=sigma), anchor_ns)


def offsets_of(fits: Sequence[ClockFit]) -> dict[str, dict[str, Any]]:
    """The alignment records of ``fits`` by file (``extra["alignment"]``)."""
    return {f.file: f.as_dict() for f in fits}
