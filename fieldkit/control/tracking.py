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
