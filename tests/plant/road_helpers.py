"""Spectral estimates of the road tests."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import signal

from fieldkit.plant.road.iso import iso8608_psd, third_octave_means


def band_ratios(
    q: np.ndarray,
    dx: float,
    n_lo: float,
    n_hi: float,
    reference: Callable[[np.ndarray], np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Band centres [1/m], Welch band means [m^3] (mean over the columns of ``q``, profiles
    sampled every ``dx`` [m]) and their ratio to ``reference(n)`` (default the class-D
    ISO 8608 PSD), in 1/3-octave bands over [n_lo, n_hi] [1/m]."""
    n, g = signal.welch(q, fs=1.0 / dx, nperseg=round(200.0 / dx), axis=0)
    g = g.mean(axis=1)
    n, g = n[1:], g[1:]
    ref = iso8608_psd(n, "D") if reference is None else reference(n)
    c, m = third_octave_means(n, g, n_lo, n_hi)
    _, r = third_octave_means(n, ref, n_lo, n_hi)
    return c, m, m / r
