"""Input checks shared by the analysis modules (one place for the error messages)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from fieldkit.core.errors import AnalysisError


def as_signal(x: ArrayLike, name: str, *, min_len: int = 1) -> np.ndarray:
    """Return ``x`` as a finite 1-D float64 array or raise :class:`AnalysisError`.

    Parameters
    ----------
    x
        The samples (any unit).
    name
        Channel or quantity name, used in the error message.
    min_len
        Fewest samples accepted.
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1:
        raise AnalysisError(
            f"{name}: expected a 1-D series of samples, got an array of shape {arr.shape}; "
            "pass one channel at a time"
        )
    if arr.size < min_len:
        raise AnalysisError(
            f"{name}: {arr.size} sample(s), at least {min_len} needed; check the time window "
            "and that the channel was recorded"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise AnalysisError(
            f"{name}: {int(bad.sum())} NaN/inf sample(s), the first at index {first}; "
            "drop or interpolate the gap (ingest flags dropouts) before analysing"
        )
    return arr


def check_rate(fs_hz: float, name: str) -> float:
    """Return ``fs_hz`` as a float, or raise if it is not a positive finite rate [Hz]."""
    fs = float(fs_hz)
    if not np.isfinite(fs) or fs <= 0.0:
        raise AnalysisError(f"{name}: sample rate must be positive and finite, got {fs_hz!r} Hz")
    return fs
