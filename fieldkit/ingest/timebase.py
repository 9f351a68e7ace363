"""One time base for every stream: clock offsets, jitter, gaps, duplicates, resampling.

Each message carries a header stamp (the device's clock) and a log time (the recorder's),
both in integer ns. ``time_base="header"`` (default) uses the stamps and moves a stream
whose offset to the reference (IMU) clock differs by more than :data:`CLOCK_TOLERANCE_S`
onto that clock; ``"log"`` uses the log times. Stamps are cleaned first (duplicates,
backward steps, outliers, :func:`clean_stamps`), gaps are reported, and
:func:`resample_to_grid` puts each stream on the analysis grid through the anti-aliasing
FIR of :func:`antialias_taps`. The clock model, the outlier rule and the filter:
``docs/ingest.md``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import signal

from fieldkit.core.errors import IngestError

STOPBAND_ATTENUATION_DB = 60.0
"""Attenuation of the anti-aliasing filter at and above the new Nyquist frequency [dB]."""
PASSBAND_FRACTION = 0.8
"""Edge of the pass band as a fraction of the lower Nyquist frequency."""
CLOCK_TOLERANCE_S = 0.05
"""Largest difference of two streams' offsets against the log clock still read as latency
and batching rather than unsynchronised clocks [s]."""
_DESIGN_MARGIN_DB = 3.0
# kaiserord's length formula is empirical and misses its target by up to ~1 dB; design for
# 63 dB so that 60 dB holds.
GAP_FACTOR = 1.5
"""A step between stamps longer than this many nominal periods is a gap."""
OUTLIER_MARGIN_S = 1.0
"""Slack beyond the span a stream's samples support before a stamp is an outlier [s]."""
MAX_ROWS_PER_SAMPLE = 20
"""Most grid samples a stream may be stretched to per sample it holds [-]: more means its
stamps are spread far beyond what its samples can support (a stream at a twentieth of the
grid rate, or one mostly missing), and the grid is refused rather than allocated."""


@dataclass(frozen=True)
class Gap:
    """A stretch of a stream with no samples."""

    start_s: float
    """Time of the last sample before the gap, from the run's time origin [s]."""
    duration_s: float
    """Time from the last sample before the gap to the first after it, less one nominal
    period (i.e. the missing time) [s]."""


@dataclass(frozen=True)
class StreamTiming:
    """What the stamps of one stream show."""

    topic: str
    n_samples: int
    """Samples after cleaning."""
    rate_hz: float
    """Nominal rate, from the median step between stamps [Hz]."""
    jitter_s: float
    """Standard deviation of the step between stamps about the nominal period, gaps
    excluded [s]."""
    n_duplicates: int
    """Samples dropped because their stamp repeated the previous one."""
    n_backward: int
    """Steps where the stamp went backwards (the stream was put in time order)."""
    gaps: tuple[Gap, ...]
    clock_offset_s: float
    """Median of log time minus header stamp [s]: latency, batching and clock offset."""
    correction_s: float
    """Added to the header stamps to put the stream on the reference clock [s]."""
    start_s: float
    """First sample on the common clock, from the run's time origin [s]."""
    end_s: float
    """Last sample on the common clock, from the run's time origin [s]."""
    n_outliers: int = 0
    """Samples dropped because their stamp lay far outside the stream's bulk."""
    outlier_offset_s: float = 0.0
    """Largest distance of a dropped outlier from the stream's median stamp [s]."""

    @property
    def gap_total_s(self) -> float:
        """Total missing time [s]."""
        return float(sum(g.duration_s for g in self.gaps))

    @property
    def longest_gap_s(self) -> float:
        """Longest gap [s] (0 without gaps)."""
        return max((g.duration_s for g in self.gaps), default=0.0)


@dataclass(frozen=True)
class CleanStamps:
    """Stamps put in order and de-duplicated, with the index of the rows kept."""

    t_ns: NDArray[np.int64]
    """Times on the common clock [ns], strictly increasing."""
    keep: NDArray[np.intp]
    """Indices into the original rows, in the order of ``t_ns``."""
    n_duplicates: int
    n_backward: int
    clock_offset_ns: int
    """Median of log time minus header stamp [ns]."""
    correction_ns: int = 0
    """Added to the header stamps to reach the reference clock [ns]."""
    n_outliers: int = 0
    """Samples dropped as outliers (the rule: ``docs/ingest.md``)."""
    outlier_offset_s: float = 0.0
    """Largest distance of a dropped outlier from the median stamp [s]."""


def log_offset_ns(stamp_ns: ArrayLike, log_time_ns: ArrayLike) -> int:
    """Median of log time minus header stamp over a stream's rows [ns]."""
    stamp = np.asarray(stamp_ns, dtype=np.int64)
    log = np.asarray(log_time_ns, dtype=np.int64)
    return int(np.median(log - stamp)) if stamp.size else 0


def clock_corrections(
    offsets_ns: Mapping[str, int], reference: str, tolerance_s: float = CLOCK_TOLERANCE_S
) -> dict[str, int]:
    """What to add to each stream's header stamps to put it on the reference's clock [ns].

    Zero for streams whose offset against the log clock is within ``tolerance_s`` of the
    reference's (their clocks agree; the difference is latency), the difference otherwise.
    """
    ref = offsets_ns[reference]
    tol = round(tolerance_s * 1e9)
    return {k: (v - ref if abs(v - ref) > tol else 0) for k, v in offsets_ns.items()}


def common_clock_ns(
    stamp_ns: ArrayLike,
    log_time_ns: ArrayLike,
    time_base: str,
    *,
    correction_ns: int = 0,
    topic: str = "",
) -> NDArray[np.int64]:
    """Times of one stream on the run's clock [ns].

    Parameters
    ----------
    stamp_ns, log_time_ns
        Header stamps and log times of the stream's rows [ns].
    time_base
        ``"header"`` (stamps plus ``correction_ns``, see :func:`clock_corrections`) or
        ``"log"`` (log times).
    """
    if time_base == "log":
        return np.asarray(log_time_ns, dtype=np.int64)
    if time_base != "header":
        raise IngestError(f"topic {topic!r}: unknown time base {time_base!r}; valid: header, log")
    return np.asarray(stamp_ns, dtype=np.int64) + np.int64(correction_ns)


def outliers(t_ns: NDArray[np.int64], margin_s: float = OUTLIER_MARGIN_S) -> NDArray[np.bool_]:
    """Which of strictly increasing stamps lie outside the span their count supports.

    A stamp is an outlier when it is farther from the median stamp than ``n`` times the
    median step plus ``margin_s`` [s] (``docs/ingest.md``). Fewer than three stamps
    have no bulk to compare with: none is an outlier.
    """
    out = np.zeros(t_ns.size, dtype=bool)
    if t_ns.size < 3:
        return out
    t = t_ns.astype(np.float64)  # differences of extreme int64 stamps overflow
    step = float(np.median(np.diff(t)))
    half_span = t_ns.size * step + margin_s * 1e9
    mid = float(t[t.size // 2])
    out[:] = np.abs(t - mid) > half_span
    return out


def clean_stamps(
    t_ns: ArrayLike,
    *,
    clock_offset_ns: int = 0,
    correction_ns: int = 0,
    drop_outliers: bool = True,
) -> CleanStamps:
    """Put stamps in time order (stable), drop exact duplicates (keeping the first) and,
    with ``drop_outliers``, stamps far outside the stream's bulk (:func:`outliers`)."""
    t = np.asarray(t_ns, dtype=np.int64)
    steps = np.diff(t)
    n_backward = int(np.count_nonzero(steps < 0))
    order = np.argsort(t, kind="stable") if n_backward else np.arange(t.size)
    ts = t[order]
    dup = np.zeros(ts.size, dtype=bool)
    dup[1:] = ts[1:] == ts[:-1]
    keep = order[~dup]
    ts = ts[~dup]
    n_out, offset_s = 0, 0.0
    if drop_outliers:
        bad = outliers(ts)
        if bad.any():
            n_out = int(np.count_nonzero(bad))
            mid = float(ts[ts.size // 2])
            offset_s = float(np.max(np.abs(ts[bad].astype(np.float64) - mid))) * 1e-9
            ts, keep = ts[~bad], keep[~bad]
    return CleanStamps(
        t_ns=ts,
        keep=keep.astype(np.intp),
        n_duplicates=int(np.count_nonzero(dup)),
        n_backward=n_backward,
        clock_offset_ns=clock_offset_ns,
        correction_ns=correction_ns,
        n_outliers=n_out,
        outlier_offset_s=offset_s,
    )


def _nominal_rate_hz(t_ns: NDArray[np.int64], *, topic: str = "") -> float:
    """Nominal sample rate from the median step of strictly increasing stamps [Hz]."""
    if t_ns.size < 2:
        raise IngestError(f"topic {topic!r}: fewer than two samples, no rate can be found")
    step = float(np.median(np.diff(t_ns)))
    return 1e9 / step


def analyse(
    topic: str, clean: CleanStamps, origin_ns: int, *, gap_factor: float = GAP_FACTOR
) -> StreamTiming:
    """Rate, jitter and gaps of a cleaned stream; times relative to ``origin_ns``."""
    t = clean.t_ns
    rate = _nominal_rate_hz(t, topic=topic)
    period = 1e9 / rate
    steps = np.diff(t).astype(np.float64)
    is_gap = steps > gap_factor * period
    regular = steps[~is_gap]
    jitter = float(np.std(regular - period)) * 1e-9 if regular.size else 0.0
    gap_idx = np.flatnonzero(is_gap)
    gaps = tuple(
        Gap(
            start_s=float(t[i] - origin_ns) * 1e-9,
            duration_s=float(steps[i] - period) * 1e-9,
        )
        for i in gap_idx
    )
    return StreamTiming(
        topic=topic,
        n_samples=int(t.size),
        rate_hz=rate,
        jitter_s=jitter,
        n_duplicates=clean.n_duplicates,
        n_backward=clean.n_backward,
        gaps=gaps,
        clock_offset_s=clean.clock_offset_ns * 1e-9,
        correction_s=clean.correction_ns * 1e-9,
        start_s=float(t[0] - origin_ns) * 1e-9,
        end_s=float(t[-1] - origin_ns) * 1e-9,
        n_outliers=clean.n_outliers,
        outlier_offset_s=clean.outlier_offset_s,
    )


def grid_rate_hz(rate_hz: float) -> float:
    """The rate of the uniform grid a stream is interpolated onto [Hz].

    The measured rate rounded to a whole Hz when within 0.5 % of it (a 999.7 Hz DAQ is a
    1 kHz DAQ with a drifting clock), so that the ratio to the analysis rate is a small
    fraction.
    """
    whole = round(rate_hz)
    if whole > 0 and abs(rate_hz - whole) <= 0.005 * whole:
        return float(whole)
    return rate_hz


def _ratio(fs_in_hz: float, fs_out_hz: float) -> Fraction:
    return Fraction(fs_out_hz / fs_in_hz).limit_denominator(1000)


@cache
def antialias_taps(fs_in_hz: float, fs_out_hz: float) -> NDArray[np.float64]:
    """Low-pass FIR for ``resample_poly`` from ``fs_in_hz`` to ``fs_out_hz``.

    Designed at the up-sampled rate ``fs_in * up`` (Kaiser window, ``scipy.signal.kaiserord``
    for :data:`STOPBAND_ATTENUATION_DB` dB), unity gain at DC, stop band from the lower of
    the two Nyquist frequencies, pass band to :data:`PASSBAND_FRACTION` of it.
    """
    ratio = _ratio(fs_in_hz, fs_out_hz)
    fs_design = fs_in_hz * ratio.numerator
    nyq_low = 0.5 * min(fs_in_hz, fs_out_hz)
    f_pass, f_stop = PASSBAND_FRACTION * nyq_low, nyq_low
    numtaps, beta = signal.kaiserord(
        STOPBAND_ATTENUATION_DB + _DESIGN_MARGIN_DB, (f_stop - f_pass) / (0.5 * fs_design)
    )
    numtaps |= 1  # odd length: a whole-sample group delay, which resample_poly removes
    taps = signal.firwin(numtaps, 0.5 * (f_pass + f_stop), window=("kaiser", beta), fs=fs_design)
    return np.asarray(taps, dtype=np.float64)


def resample_uniform(x: ArrayLike, fs_in_hz: float, fs_out_hz: float) -> NDArray[np.float64]:
    """Resample a uniformly sampled signal (along axis 0) with anti-aliasing.

    Sample ``k`` of the result is at time ``k / fs_out_hz`` when sample ``j`` of ``x`` is
    at ``j / fs_in_hz`` (``resample_poly`` removes the filter's delay). Edges are padded
    by a fitted line (``padtype="line"``) so that offsets such as gravity do not ring.
    """
    arr = np.asarray(x, dtype=np.float64)
    ratio = _ratio(fs_in_hz, fs_out_hz)
    if ratio == 1:
        return arr.copy()
    taps = antialias_taps(fs_in_hz, fs_out_hz)
    out = signal.resample_poly(
        arr, ratio.numerator, ratio.denominator, axis=0, window=taps, padtype="line"
    )
    return np.asarray(out, dtype=np.float64)


def resample_to_grid(
    t_s: ArrayLike,
    x: ArrayLike,
    rate_hz: float,
    fs_out_hz: float,
    n_out: int,
    *,
    topic: str = "",
) -> NDArray[np.float64]:
    """Put one stream on the analysis grid ``k / fs_out_hz``, ``k = 0 .. n_out - 1``.

    Parameters
    ----------
    t_s
        Sample times of the stream from the run's time origin [s], strictly increasing.
    x
        Values, shape ``(n,)`` or ``(n, k)``.
    rate_hz
        The stream's nominal rate [Hz].
    fs_out_hz
        Analysis rate [Hz].
    n_out
        Number of output samples.

    topic
        Names the stream in errors.

    Notes
    -----
    Streams slower than the analysis rate are interpolated linearly: up-sampling adds no
    aliases, and the slow streams (speed, temperature) are smooth. Non-finite values are
    bridged by linear interpolation between their finite neighbours (callers flag them,
    :func:`fieldkit.ingest.quality.fill_nonfinite`) so that the filter never spreads them;
    a column without any finite value comes out all NaN.

    Raises
    ------
    IngestError
        The intermediate grid at the stream's own rate would hold more than
        :data:`MAX_ROWS_PER_SAMPLE` samples per sample of the stream (a rate from the
        median step that its samples cannot support).
    """
    t = np.asarray(t_s, dtype=np.float64)
    arr = np.asarray(x, dtype=np.float64)
    finite = np.isfinite(arr)
    if not finite.all():
        return _resample_nonfinite(t, arr, finite, rate_hz, fs_out_hz, n_out, topic)
    t_out = np.arange(n_out) / fs_out_hz
    if rate_hz <= fs_out_hz * 1.001:
        return _interp(t_out, t, arr)
    fs_grid = grid_rate_hz(rate_hz)
    ratio = _ratio(fs_grid, fs_out_hz)
    n_grid = int(np.ceil(n_out * ratio.denominator / ratio.numerator)) + 1
    if n_grid > MAX_ROWS_PER_SAMPLE * t.size + n_out:
        raise IngestError(
            f"topic {topic!r}: {t.size} samples at {rate_hz:.6g} Hz (median step) cannot "
            f"support {n_grid} grid samples over {n_out / fs_out_hz:.6g} s; its stamps are "
            "inconsistent (check the stream's stamps or use --time-base log)"
        )
    on_grid = _on_grid_already(t, arr, fs_grid, n_grid)
    if on_grid is None:
        on_grid = _interp(np.arange(n_grid) / fs_grid, t, arr)
    out = resample_uniform(on_grid, fs_grid, fs_out_hz)
    if out.shape[0] < n_out:  # pragma: no cover - n_grid is chosen to cover n_out
        raise IngestError(f"resampling produced {out.shape[0]} < {n_out} samples")
    return out[:n_out]


def _resample_nonfinite(
    t: NDArray[np.float64],
    arr: NDArray[np.float64],
    finite: NDArray[np.bool_],
    rate_hz: float,
    fs_out_hz: float,
    n_out: int,
    topic: str,
) -> NDArray[np.float64]:
    """:func:`resample_to_grid` of values holding NaN or inf, column by column."""
    cols = arr.reshape(arr.shape[0], -1)
    ok = finite.reshape(arr.shape[0], -1)
    out = np.full((n_out, cols.shape[1]), np.nan)
    for j in range(cols.shape[1]):
        good = ok[:, j]
        if not good.any():
            continue
        col = cols[:, j] if good.all() else np.interp(t, t[good], cols[good, j])
        out[:, j] = resample_to_grid(t, col, rate_hz, fs_out_hz, n_out, topic=topic)
    return out.reshape((n_out, *arr.shape[1:]))


def _on_grid_already(
    t: NDArray[np.float64], x: NDArray[np.float64], fs_grid: float, n_grid: int
) -> NDArray[np.float64] | None:
    """The samples themselves when they already sit on the grid ``j / fs_grid`` (a DAQ
    whose clock is the run's, with no gap), else None. Saves the interpolation."""
    pos = t * fs_grid
    k0 = -round(float(pos[0]))
    if k0 < 0 or abs(pos[0] + k0) > 1e-6 or np.max(np.abs(np.diff(pos) - 1.0)) > 1e-6:
        return None
    out = x[k0 : k0 + n_grid]
    if out.shape[0] < n_grid:  # hold the last value, as np.interp does
        pad = [(0, n_grid - out.shape[0])] + [(0, 0)] * (x.ndim - 1)
        out = np.pad(out, pad, mode="edge")
    return out


def _interp(
    t_out: NDArray[np.float64], t: NDArray[np.float64], x: NDArray[np.float64]
) -> NDArray[np.float64]:
    if x.ndim == 1:
        return np.interp(t_out, t, x)
    return np.column_stack([np.interp(t_out, t, x[:, j]) for j in range(x.shape[1])])
