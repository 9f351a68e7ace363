"""Quality flags of an ingested run.

Each check returns :class:`~fieldkit.core.run.QualityFlag` objects with a severity:
``"info"`` (noted, harmless), ``"warning"`` (usable with care) or ``"error"`` (not usable
for comparisons: :attr:`fieldkit.core.run.Run.usable` is False). The thresholds, each with
its reason, are :class:`QualityThresholds`. See ``docs/ingest.md``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fieldkit.core.run import QualityFlag
from fieldkit.ingest.timebase import StreamTiming
from fieldkit.recording.model import ReadProblem, Truncation
from fieldkit.sensors.calibration import ChannelCalibration


@dataclass(frozen=True)
class QualityThresholds:
    """Where a finding becomes a warning or an error."""

    saturation_error_fraction: float = 0.01
    """Fraction of a channel's samples at the ends of its span above which the run is not
    usable [-]: clipped peaks bias RMS and peak-to-peak low. Any saturation warns."""
    out_of_range_margin_v: float = 0.1
    """Volts beyond the rated output span that cannot be a measurement [V] (a 1-5 V live
    zero reading 0 V is a broken wire)."""
    out_of_range_error_fraction: float = 0.001
    """Fraction of out-of-range samples above which the run is not usable [-]."""
    dropout_warn_s: float = 0.02
    """A gap longer than this is reported as a dropout [s] (4 analysis samples at 200 Hz;
    shorter gaps are single lost messages, bridged by interpolation)."""
    dropout_error_s: float = 0.25
    """A single gap this long makes the run unusable [s]: interpolation across a quarter
    of a second hides a whole body-mode cycle (0.7-4 Hz)."""
    dropout_error_fraction: float = 0.02
    """Missing time as a fraction of the run above which the run is not usable [-]."""
    jitter_info_fraction: float = 0.1
    """Stamp jitter, as a fraction of the nominal period, worth noting [-]."""
    speed_band_fraction: float = 0.10
    """Allowed deviation of the mean ground speed from the target [-] (the paper holds
    15 km/h by driver; +-10 % is the band a campaign's runs are accepted in)."""
    duplicate_error_fraction: float = 0.01
    """Fraction of duplicate or backward stamps above which the stream is not trusted."""
    nonfinite_error_fraction: float = 0.01
    """Fraction of a channel's samples that are NaN or inf above which the run is not
    usable [-]: each is bridged by interpolation, and more than a few hide the signal.
    A stretch of them as long as :attr:`dropout_error_s` is an error too."""


def fill_nonfinite(x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Bridge NaN and inf samples (along axis 0) by linear interpolation between their
    finite neighbours, column by column; return the values and the rows that held any.

    Ends hold the nearest finite value; a column without any finite value becomes all NaN.
    Values that are all finite are returned as they are (the same array), so that clean
    data goes through unchanged.
    """
    arr = np.asarray(x, dtype=np.float64)
    finite = np.isfinite(arr)
    if finite.all():
        return arr, np.zeros(arr.shape[0], dtype=bool)
    out = np.array(arr, dtype=np.float64, copy=True).reshape(arr.shape[0], -1)
    ok = finite.reshape(arr.shape[0], -1)
    idx = np.arange(arr.shape[0], dtype=np.float64)
    for j in range(out.shape[1]):
        good = ok[:, j]
        if good.all():
            continue
        out[:, j] = np.interp(idx, idx[good], out[good, j]) if good.any() else np.nan
    bad_rows = np.asarray(~ok.all(axis=1), dtype=bool)
    return out.reshape(arr.shape), bad_rows


def _longest_run(mask: NDArray[np.bool_]) -> int:
    """Length of the longest stretch of True in ``mask``."""
    if not mask.any():
        return 0
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return int(np.max(np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)))


def nonfinite_flags(
    bad_rows: ArrayLike,
    *,
    channel: str,
    what: str,
    rate_hz: float,
    th: QualityThresholds,
    affects: str = "",
    all_bad: bool = False,
) -> list[QualityFlag]:
    """NaN or inf samples of one channel: their count, share and longest stretch.

    Parameters
    ----------
    bad_rows
        Which samples held a non-finite value.
    channel
        The flag's channel (the run column it affects first).
    what
        Where the samples came from, for the message (file, topic and field).
    rate_hz
        The channel's sample rate [Hz], for the stretch in seconds.
    affects
        The run columns built from it, for the message.
    all_bad
        Some column of the channel has no finite sample at all (its run columns are NaN).
    """
    bad = np.asarray(bad_rows, dtype=bool)
    n_bad = int(np.count_nonzero(bad))
    if not n_bad:
        return []
    n = bad.size
    frac = n_bad / n
    longest_s = _longest_run(bad) / rate_hz if rate_hz > 0 else float("inf")
    into = f" ({affects})" if affects else ""
    if all_bad or n_bad == n:
        action = f"no finite value: {affects or channel} is NaN and cannot support metrics"
    else:
        action = "bridged by linear interpolation from the neighbouring samples"
    error = all_bad or frac > th.nonfinite_error_fraction or longest_s >= th.dropout_error_s
    return [
        QualityFlag(
            "non_finite",
            channel,
            f"{what}{into}: {n_bad} of {n} samples ({frac:.2%}) are NaN or inf, longest "
            f"stretch {longest_s:.3f} s; {action}",
            "error" if error else "warning",
        )
    ]


def analog_flags(
    channel: str,
    volts: ArrayLike,
    cal: ChannelCalibration,
    th: QualityThresholds,
    *,
    topic: str = "/daq/analog",
) -> list[QualityFlag]:
    """Saturation and out-of-range checks of one raw analog channel."""
    v = np.asarray(volts)
    n = max(v.size, 1)
    flags: list[QualityFlag] = []
    bad = cal.out_of_range(v, th.out_of_range_margin_v)
    n_bad = int(np.count_nonzero(bad))
    if n_bad:
        frac = n_bad / n
        flags.append(
            QualityFlag(
                "out_of_range",
                channel,
                f"{topic} {channel}: {n_bad} samples ({frac:.2%}) outside the rated output "
                f"{cal.volts_lo:g}-{cal.volts_hi:g} V by more than {th.out_of_range_margin_v:g} V "
                f"(min {float(v.min()):.3f} V, max {float(v.max()):.3f} V): broken wire, short "
                "or wrong channel",
                "error" if frac > th.out_of_range_error_fraction else "warning",
            )
        )
    sat = cal.saturated(v) & ~bad
    n_sat = int(np.count_nonzero(sat))
    if n_sat:
        frac = n_sat / n
        flags.append(
            QualityFlag(
                "saturation",
                channel,
                f"{topic} {channel}: {n_sat} samples ({frac:.2%}) at the end of the "
                f"{cal.range_lo:g}..{cal.range_hi:g} {cal.unit} range",
                "error" if frac > th.saturation_error_fraction else "warning",
            )
        )
    return flags


def timing_flags(
    timing: StreamTiming, duration_s: float, th: QualityThresholds, *, source: str = ""
) -> list[QualityFlag]:
    """Dropouts, duplicate and backward stamps, and jitter of one stream."""
    where = f"{source} [{timing.topic}]" if source else timing.topic
    flags: list[QualityFlag] = []
    long_gaps = [g for g in timing.gaps if g.duration_s > th.dropout_warn_s]
    if long_gaps:
        total = sum(g.duration_s for g in long_gaps)
        first = ", ".join(f"{g.duration_s:.3f} s at t={g.start_s:.3f} s" for g in long_gaps[:5])
        more = f" and {len(long_gaps) - 5} more" if len(long_gaps) > 5 else ""
        error = timing.longest_gap_s >= th.dropout_error_s or (
            duration_s > 0 and total / duration_s > th.dropout_error_fraction
        )
        flags.append(
            QualityFlag(
                "dropout",
                timing.topic,
                f"{where}: {len(long_gaps)} gaps, {total:.3f} s missing ({first}{more}); "
                "bridged by linear interpolation",
                "error" if error else "warning",
            )
        )
    n = max(timing.n_samples + timing.n_duplicates + timing.n_outliers, 1)
    if timing.n_outliers:
        flags.append(
            QualityFlag(
                "outlier_stamps",
                timing.topic,
                f"{where}: {timing.n_outliers} stamp{'s' if timing.n_outliers > 1 else ''} "
                f"far outside the stream's span (up to {timing.outlier_offset_s:.6g} s from "
                "its median stamp); dropped with their samples",
                "error" if timing.n_outliers / n > th.duplicate_error_fraction else "warning",
            )
        )
    for count, code, what in (
        (timing.n_duplicates, "duplicate_stamps", "duplicate stamps (later copies dropped)"),
        (timing.n_backward, "non_monotonic", "stamps that step backwards (put in time order)"),
    ):
        if count:
            flags.append(
                QualityFlag(
                    code,
                    timing.topic,
                    f"{where}: {count} {what}",
                    "error" if count / n > th.duplicate_error_fraction else "warning",
                )
            )
    period = 1.0 / timing.rate_hz
    if timing.jitter_s > th.jitter_info_fraction * period:
        flags.append(
            QualityFlag(
                "jitter",
                timing.topic,
                f"{where}: stamp jitter {timing.jitter_s * 1e3:.3f} ms "
                f"({timing.jitter_s / period:.0%} of the {period * 1e3:.3f} ms period)",
                "info",
            )
        )
    return flags


def clock_flags(timings: Sequence[StreamTiming], *, source: str = "") -> list[QualityFlag]:
    """Report streams whose header clock was not synchronised with the reference's."""
    moved = [t for t in timings if t.correction_s != 0.0]
    if not moved:
        return []
    listed = ", ".join(f"{t.topic} {t.correction_s:+.4f} s" for t in moved)
    return [
        QualityFlag(
            "clock",
            "",
            f"{source}: unsynchronised stream clocks; moved onto the reference clock by "
            f"{listed} (from their offsets against the log clock)",
            "warning",
        )
    ]


def speed_flags(
    speed_mps: ArrayLike, target_mps: float, th: QualityThresholds, *, topic: str = ""
) -> list[QualityFlag]:
    """Mean ground speed outside the band around the target."""
    v = np.asarray(speed_mps, dtype=np.float64)
    v = v[np.isfinite(v)]  # non-finite speed has its own flag
    if v.size == 0 or not np.isfinite(target_mps) or target_mps <= 0:
        return []
    mean = float(np.mean(v))
    dev = (mean - target_mps) / target_mps
    if abs(dev) <= th.speed_band_fraction:
        return []
    return [
        QualityFlag(
            "speed_band",
            topic or "speed",
            f"mean speed {mean:.3f} m/s ({mean * 3.6:.2f} km/h) is {dev:+.1%} off the target "
            f"{target_mps:.3f} m/s; the band is +-{th.speed_band_fraction:.0%}",
            "error",
        )
    ]


def truncation_flags(truncated: Truncation | None, source: str, start_ns: int) -> list[QualityFlag]:
    """The file ends early: the readable part is kept, the run is not usable."""
    if truncated is None:
        return []
    when = (
        f", last complete message at t={(truncated.log_time_ns - start_ns) * 1e-9:.3f} s"
        if truncated.log_time_ns is not None
        else ""
    )
    return [
        QualityFlag(
            "truncated",
            "",
            f"{source}: {truncated.what} at byte {truncated.byte_offset}{when}; the readable "
            "part was ingested",
            "error",
        )
    ]


def read_problem_flags(problems: Iterable[ReadProblem]) -> list[QualityFlag]:
    """The reader's notes about a file whose rest was usable."""
    return [QualityFlag("read_problem", p.topic, str(p), "warning") for p in problems]
