"""Time-domain metrics of the paper's tables: RMS, peak-to-peak over a window, improvement.

:func:`ptp` over a window (Table 3: the first 10 s), :func:`rms` about zero (Tables 4, 6;
``detrend=True`` about the mean), :func:`improvement_rate`
``(passive - active) / passive x 100 %`` (positive = better) and :func:`relative_change`,
the opposite sign Table 3 prints. The observer's Er of Eq. (9) is in
:mod:`fieldkit.control.tracking`. See ``docs/analysis.md``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from fieldkit.analysis._validate import as_signal
from fieldkit.core.errors import AnalysisError


def select_window(
    x: ArrayLike,
    t_s: ArrayLike,
    window_s: tuple[float, float],
    *,
    name: str = "signal",
) -> np.ndarray:
    """Samples of ``x`` whose time lies in the half-open window ``[start, end)``.

    Parameters
    ----------
    x
        Samples (any unit).
    t_s
        Time of each sample [s], same length as ``x``, increasing.
    window_s
        ``(start, end)`` [s]; ``(0.0, 10.0)`` is Table 3's "first 10 s".
    name
        Channel name for error messages.

    Returns
    -------
    numpy.ndarray
        The selected samples (a copy).
    """
    arr = as_signal(x, name)
    t = as_signal(t_s, f"{name} time")
    if t.shape != arr.shape:
        raise AnalysisError(
            f"{name}: {arr.size} samples but {t.size} time stamps; pass the run's 't' column"
        )
    start, end = float(window_s[0]), float(window_s[1])
    if not end > start:
        raise AnalysisError(
            f"{name}: window {window_s!r} s is empty; give (start, end), end > start"
        )
    keep = (t >= start) & (t < end)
    if not keep.any():
        raise AnalysisError(
            f"{name}: no samples in the window [{start:g}, {end:g}) s; the series covers "
            f"[{t[0]:g}, {t[-1]:g}] s"
        )
    return arr[keep].copy()


def _windowed(
    x: ArrayLike, t_s: ArrayLike | None, window_s: tuple[float, float] | None, name: str
) -> np.ndarray:
    if window_s is None:
        return as_signal(x, name)
    if t_s is None:
        raise AnalysisError(f"{name}: a time window was given without the time stamps t_s [s]")
    return select_window(x, t_s, window_s, name=name)


def rms(
    x: ArrayLike,
    *,
    t_s: ArrayLike | None = None,
    window_s: tuple[float, float] | None = None,
    detrend: bool = False,
    name: str = "signal",
) -> float:
    """Root mean square ``sqrt(mean(x**2))``, in the unit of ``x``.

    Parameters
    ----------
    x
        Samples, uniformly spaced (any unit, e.g. [m/s^2]).
    t_s, window_s
        Optional time stamps [s] and ``(start, end)`` window [s] (half-open).
    detrend
        Subtract the mean first (then the result is the standard deviation, ddof = 0).
    name
        Channel name for error messages.
    """
    arr = _windowed(x, t_s, window_s, name)
    if detrend:
        arr = arr - arr.mean()
    return float(np.sqrt(np.mean(arr * arr)))


def ptp(
    x: ArrayLike,
    *,
    t_s: ArrayLike | None = None,
    window_s: tuple[float, float] | None = None,
    name: str = "signal",
) -> float:
    """Peak-to-peak value ``max(x) - min(x)`` (Table 3), in the unit of ``x``.

    Parameters
    ----------
    x
        Samples (any unit).
    t_s, window_s
        Optional time stamps [s] and ``(start, end)`` window [s] (half-open); Table 3 uses
        the first 10 s, ``window_s=(0.0, 10.0)``.
    name
        Channel name for error messages.
    """
    arr = _windowed(x, t_s, window_s, name)
    return float(arr.max() - arr.min())


def improvement_rate(passive: float, active: float) -> float:
    """Improvement rate of Tables 4 and 6 [%]: ``(passive - active) / passive x 100``.

    Positive = the active suspension lowered the metric (better); 0 = no change; negative =
    worse.

    Parameters
    ----------
    passive
        Metric of the passive (baseline) suspension, > 0 (e.g. an RMS [m/s^2]).
    active
        The same metric, same unit, for the controller under test.
    """
    p = float(passive)
    a = float(active)
    if not (np.isfinite(p) and np.isfinite(a)):
        raise AnalysisError(f"improvement rate: NaN/inf in the metrics ({p!r}, {a!r})")
    if p <= 0.0:
        raise AnalysisError(
            f"improvement rate: the passive (baseline) metric must be > 0 to divide by it, "
            f"got {p!r}; check the baseline run and channel"
        )
    return (p - a) / p * 100.0


def relative_change(passive: float, active: float) -> float:
    """Relative change ``(active - passive) / passive x 100`` [%], Table 3's printed sign.

    Equal to ``-improvement_rate(passive, active)``.
    """
    return -improvement_rate(passive, active)
