"""The observer tracking index Er of Eq. (9).

Er = [1 - sqrt(sum (z - z')^2) / sqrt(sum z^2)] x 100 %, with z the true signal and z' its
estimate over the same N samples. Er = 100 % is a perfect estimate; an estimate of zero
gives 0 %; an estimate worse than zero (e.g. opposite sign) gives a negative Er, which is
reported as it is, not clipped.

Closed forms used by the tests: an estimate z' = (1 - k) z gives Er = 100 (1 - |k|); a
sinusoid estimated with a phase lag delta over whole periods gives
Er = 100 (1 - 2 |sin(delta / 2)|).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from fieldkit.core.errors import AnalysisError


def tracking_index(true: ArrayLike, estimate: ArrayLike, *, name: str = "signal") -> float:
    """Tracking index Er of Eq. (9) [%].

    Parameters
    ----------
    true
        True values z of the observed signal, 1-D (any unit).
    estimate
        Estimated values z' in the same unit, same length.
    name
        Name of the signal, used in error messages.

    Returns
    -------
    float
        Er in percent (100 = perfect tracking; may be negative).

    Raises
    ------
    AnalysisError
        If the arrays differ in shape, are empty, hold NaN/inf, or the true signal is zero.
    """
    z = np.asarray(true, dtype=np.float64)
    ze = np.asarray(estimate, dtype=np.float64)
    if z.ndim != 1 or z.shape != ze.shape:
        raise AnalysisError(
            f"tracking index of {name!r}: true and estimate must be 1-D of one length, "
            f"got shapes {z.shape} and {ze.shape}; align the two series first"
        )
    if z.size == 0:
        raise AnalysisError(f"tracking index of {name!r}: no samples; pass a non-empty series")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(ze))):
        raise AnalysisError(
            f"tracking index of {name!r}: NaN or inf in the data; drop or fill those samples"
        )
    norm = float(np.sqrt(np.sum(z * z)))
    if norm == 0.0:
        raise AnalysisError(
            f"tracking index of {name!r}: the true signal is identically zero, so Er (Eq. 9) "
            "is undefined; check that the right channel was chosen"
        )
    err = float(np.sqrt(np.sum((z - ze) ** 2)))
    return (1.0 - err / norm) * 100.0  # Eq. (9)


BODY_BAND_HZ: tuple[float, float] = (0.5, 4.0)
"""Band of the body modes (heave, pitch, roll) for the band-limited Er [Hz]."""
WHEEL_BAND_HZ: tuple[float, float] = (5.0, 15.0)
"""Band of the wheel-hop modes for the band-limited Er [Hz]."""


def band_tracking_index(
    true: ArrayLike,
    estimate: ArrayLike,
    fs_hz: float,
    band_hz: tuple[float, float],
    *,
    name: str = "signal",
) -> float:
    """Er of Eq. (9) [%] of the two signals' content in ``band_hz`` [Hz] only.

    Both are band-passed by the same zero-phase 4th-order Butterworth filter
    (``scipy.signal.sosfiltfilt``), so the filter adds neither lag nor gain error of its
    own; a good overall Er then cannot hide a bad estimate in a band that carries little of
    the signal's power (the wheel hop in a sprung velocity, say).

    Parameters
    ----------
    true, estimate
        True and estimated series, 1-D, one length, sampled at ``fs_hz``.
    fs_hz
        Sample rate [Hz].
    band_hz
        (low, high) edges [Hz], ``0 < low < high < fs_hz / 2``.
    name
        Name of the signal, used in error messages.
    """
    from scipy.signal import butter, sosfiltfilt

    lo, hi = band_hz
    if not (np.isfinite(fs_hz) and 0.0 < lo < hi < 0.5 * fs_hz):
        raise AnalysisError(
            f"band-limited Er of {name!r}: band {band_hz} Hz must satisfy "
            f"0 < low < high < fs/2 = {0.5 * fs_hz:g} Hz; choose a band inside Nyquist"
        )
    z = np.asarray(true, dtype=np.float64)
    ze = np.asarray(estimate, dtype=np.float64)
    if z.ndim != 1 or z.shape != ze.shape or z.size < 32:
        raise AnalysisError(
            f"band-limited Er of {name!r}: need two 1-D series of one length (>= 32 samples), "
            f"got shapes {z.shape} and {ze.shape}"
        )
    sos = butter(4, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
    return tracking_index(
        sosfiltfilt(sos, z), sosfiltfilt(sos, ze), name=f"{name} {lo:g}-{hi:g} Hz"
    )
