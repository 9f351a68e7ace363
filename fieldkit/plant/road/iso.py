"""ISO 8608 road roughness: the class table, the displacement PSD, classification, and the
filtered-white-noise generator of the paper's Eq. (8), corrected.

Units: spatial frequency ``n`` in cycles/m [1/m], displacement PSD ``Gd(n)`` one-sided in
[m^3], heights in [m], speeds in [m/s], sample rates in [Hz]. The corrected Eq. (8) is
``q' = -2 pi n_c v q + 2 pi n_ref sqrt(Gd(n_ref) v) w``; the road conventions ``"iso"``
(the ISO 8608 PSD) and ``"paper"`` (the doubled PSD the paper's Table 4 is consistent with)
differ in the intensity of ``w``. The misprint and the derivation: ``docs/plant.md``
("ISO 8608 and Eq. (8)")."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, signal

from fieldkit.core.errors import RoadError, unknown_name

FloatArray = NDArray[np.float64]

N_REF_PER_M = 0.1
"""ISO 8608 reference spatial frequency n0 [1/m] (cycles per metre)."""
N_CUT_PER_M = 0.011
"""Low-wavenumber cut-off n_c of Eq. (8) [1/m]; printed as "n0" in the paper."""
WAVINESS = 2.0
"""ISO 8608 waviness w (slope of log Gd against log n is -w)."""

CONVENTIONS: tuple[str, ...] = ("iso", "paper")
"""Road PSD conventions: ``iso`` (correct ISO 8608 PSD) and ``paper`` (doubled PSD)."""

_PSD_FACTOR = {"iso": 1.0, "paper": 2.0}


def psd_factor(convention: str) -> float:
    """Factor on the ISO 8608 PSD that a convention produces (iso 1, paper 2).

    Parameters
    ----------
    convention
        ``"iso"`` or ``"paper"``.
    """
    try:
        return _PSD_FACTOR[convention]
    except KeyError:
        raise unknown_name("road convention", convention, CONVENTIONS) from None


@dataclass(frozen=True)
class RoadClass:
    """One ISO 8608 road class.

    Attributes
    ----------
    letter
        Class letter ``"A"`` .. ``"H"``.
    gd_n0_m3
        Geometric mean of the class, Gd(n0) at n0 = 0.1 1/m [m^3].
    lower_m3
        Lower class bound of Gd(n0) [m^3] (0 for class A).
    upper_m3
        Upper class bound of Gd(n0) [m^3] (inf for class H).
    """

    letter: str
    gd_n0_m3: float
    lower_m3: float
    upper_m3: float

    def contains(self, gd_n0_m3: float) -> bool:
        """Whether a Gd(n0) [m^3] lies in this class (lower bound inclusive)."""
        return self.lower_m3 <= gd_n0_m3 < self.upper_m3


def _build_classes() -> dict[str, RoadClass]:
    # ISO 8608 Table 1: the class means grow by 4x (a factor 2 in height) from 16e-6 m^3
    # for class A; each bound is the geometric midpoint between neighbouring means
    # (mean/2 .. mean*2). Class A has no lower bound, class H no upper one. The tests check
    # these against the standard's table typed in independently.
    letters = "ABCDEFGH"
    classes: dict[str, RoadClass] = {}
    for k, letter in enumerate(letters):
        mean = 16e-6 * 4.0**k
        lower = 0.0 if k == 0 else mean / 2.0
        upper = np.inf if k == len(letters) - 1 else mean * 2.0
        classes[letter] = RoadClass(letter, mean, lower, upper)
    return classes


ISO8608_CLASSES: dict[str, RoadClass] = _build_classes()
"""The ISO 8608 classes A..H by letter."""


def road_class(cls: str | RoadClass) -> RoadClass:
    """Look up an ISO 8608 class by letter (``"D"``, ``"d"`` or ``"class-d"``).

    Raises
    ------
    ParameterError
        If the letter is not A..H; the message lists the valid letters.
    """
    if isinstance(cls, RoadClass):
        return cls
    key = cls.strip().upper().removeprefix("CLASS-").removeprefix("CLASS ")
    try:
        return ISO8608_CLASSES[key]
    except KeyError:
        raise unknown_name("ISO 8608 road class", cls, tuple(ISO8608_CLASSES)) from None


def iso8608_psd(
    n_per_m: FloatArray | float, cls: str | RoadClass | float, *, waviness: float = WAVINESS
) -> FloatArray:
    """ISO 8608 one-sided displacement PSD ``Gd(n) = Gd(n0) * (n/n0)**-w`` [m^3].

    Parameters
    ----------
    n_per_m
        Spatial frequency [1/m], > 0.
    cls
        Class letter / :class:`RoadClass` (its mean is used) or Gd(n0) itself [m^3].
    waviness
        ISO 8608 waviness w (2 for the classes of the standard).
    """
    gd = float(cls) if isinstance(cls, float | int) else road_class(cls).gd_n0_m3
    n = np.asarray(n_per_m, dtype=np.float64)
    if np.any(n <= 0.0):
        raise RoadError("iso8608_psd: spatial frequency must be > 0 [1/m]")
    return np.asarray(gd * (n / N_REF_PER_M) ** (-waviness), dtype=np.float64)


def eq8_psd(
    n_per_m: FloatArray | float,
    gd_n0_m3: float,
    *,
    convention: str = "iso",
    n_cut_per_m: float = N_CUT_PER_M,
) -> FloatArray:
    """Spatial one-sided PSD of the corrected Eq. (8) process [m^3].

    ``factor * Gd(n_ref) * n_ref**2 / (n**2 + n_c**2)`` with factor 1 (iso) or 2 (paper).
    The same shape is used for :class:`fieldkit.plant.road.section.RoadSection`.
    """
    n = np.asarray(n_per_m, dtype=np.float64)
    fac = psd_factor(convention)
    return np.asarray(fac * gd_n0_m3 * N_REF_PER_M**2 / (n**2 + n_cut_per_m**2))


@dataclass(frozen=True)
class Iso8608Fit:
    """Result of :func:`classify`.

    Attributes
    ----------
    road_class
        The ISO 8608 class whose bounds contain ``gd_n0_m3``.
    gd_n0_m3
        Fitted Gd(n0) with the waviness fixed at 2 [m^3].
    waviness
        Free-slope fit of the waviness w (for information; ISO 8608 classes assume 2).
    n_min_per_m, n_max_per_m
        Spatial-frequency band of the fit [1/m].
    """

    road_class: RoadClass
    gd_n0_m3: float
    waviness: float
    n_min_per_m: float
    n_max_per_m: float


def classify(
    n_per_m: FloatArray,
    gd_m3: FloatArray,
    *,
    n_min_per_m: float = 0.05,
    n_max_per_m: float = 2.0,
) -> Iso8608Fit:
    """ISO 8608 class of a measured one-sided displacement PSD.

    The PSD is averaged in 1/3-octave bands over ``[n_min, n_max]`` (so that the linear
    frequency grid of an FFT does not over-weight high frequencies), and the model
    ``Gd(n0) (n/n0)**-w`` is averaged over the same frequencies of each band; the fit is
    least squares on the logarithms of the band means. ``Gd(n0)`` with ``w`` fixed at 2
    decides the class, as in ISO 8608; a second fit with ``w`` free gives the waviness.
    Both are exact for a PSD that is a power law.

    Parameters
    ----------
    n_per_m
        Spatial frequencies [1/m] (e.g. from :func:`scipy.signal.welch` with ``fs = 1/dx``).
    gd_m3
        One-sided PSD at those frequencies [m^3].
    n_min_per_m, n_max_per_m
        Fit band [1/m].

    Raises
    ------
    RoadError
        If fewer than three 1/3-octave bands hold data, or the PSD is not positive.
    """
    n = np.asarray(n_per_m, dtype=np.float64)
    g = np.asarray(gd_m3, dtype=np.float64)
    if n.shape != g.shape:
        raise RoadError(f"classify: n ({n.shape}) and PSD ({g.shape}) differ in shape")
    keep = (n >= n_min_per_m) & (n <= n_max_per_m)
    n, g = n[keep], g[keep]
    _, means = third_octave_means(n, g, n_min_per_m, n_max_per_m)
    if means.size < 3:
        raise RoadError(
            f"classify: fewer than 3 third-octave bands with data in "
            f"[{n_min_per_m}, {n_max_per_m}] 1/m; use a longer profile or a finer grid"
        )
    if np.any(means <= 0.0):
        raise RoadError("classify: the PSD must be positive in the fit band")
    log_m = np.log(means)

    def fit(w: float) -> tuple[float, float]:
        # log(Gd(n0)) and the residual sum of squares for waviness w
        _, shape = third_octave_means(n, (n / N_REF_PER_M) ** (-w), n_min_per_m, n_max_per_m)
        log_a = float(np.mean(log_m - np.log(shape)))
        resid = log_m - log_a - np.log(shape)
        return log_a, float(resid @ resid)

    log_gd, _ = fit(WAVINESS)
    gd_fixed = float(np.exp(log_gd))
    free = optimize.minimize_scalar(
        lambda w: fit(w)[1], bounds=(0.0, 6.0), method="bounded", options={"xatol": 1e-10}
    )
    cls = next(c for c in ISO8608_CLASSES.values() if c.contains(gd_fixed))
    return Iso8608Fit(cls, gd_fixed, float(free.x), n_min_per_m, n_max_per_m)


def third_octave_means(
    n_per_m: FloatArray, psd: FloatArray, n_min_per_m: float, n_max_per_m: float
) -> tuple[FloatArray, FloatArray]:
    """Average a PSD in (about) 1/3-octave bands from ``n_min`` up to ``n_max``.

    The band edges are log-spaced from ``n_min`` to ``n_max`` with the smallest number of
    bands that makes each at most 1/3 octave wide; the last band includes ``n_max``.
    Returns the geometric band centres [1/m] and the band means (same unit as ``psd``) of
    the bands that contain at least one frequency.
    """
    n_bands = int(np.ceil(3.0 * np.log2(n_max_per_m / n_min_per_m) - 1e-9))
    edges = np.geomspace(n_min_per_m, n_max_per_m, n_bands + 1)
    centres: list[float] = []
    means: list[float] = []
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        sel = (n_per_m >= lo) & ((n_per_m < hi) | ((i == n_bands - 1) & (n_per_m <= hi)))
        if np.any(sel):
            centres.append(float(np.sqrt(lo * hi)))
            means.append(float(np.mean(psd[sel])))
    return np.asarray(centres), np.asarray(means)


def spatial_psd(
    profile_m: FloatArray, dx_m: float, *, segment_m: float = 200.0
) -> tuple[FloatArray, FloatArray]:
    """One-sided displacement PSD of a profile sampled every ``dx_m`` (Welch, Hann, 50 %).

    Parameters
    ----------
    profile_m
        Heights [m], shape (N,) or (N, k) (each column on its own).
    dx_m
        Sample spacing [m].
    segment_m
        Welch segment length [m]; the frequency resolution is ``1/segment_m`` [1/m].

    Returns
    -------
    n_per_m, gd_m3
        Spatial frequencies [1/m] and PSD [m^3] (shape (F,) or (F, k)).
    """
    nperseg = min(round(segment_m / dx_m), np.shape(profile_m)[0])
    n, g = signal.welch(profile_m, fs=1.0 / dx_m, nperseg=nperseg, axis=0, detrend="constant")
    return np.asarray(n), np.asarray(g)


def eq8_tracks(
    gd_n0_m3: float,
    speed_mps: float,
    n_samples: int,
    fs_hz: float,
    rng: np.random.Generator,
    *,
    convention: str = "iso",
    rho: float = 0.0,
    n_cut_per_m: float = N_CUT_PER_M,
) -> FloatArray:
    """Left and right road heights from the corrected Eq. (8) at constant speed [m].

    The first-order filter is discretised exactly (the exact transition of the
    Ornstein-Uhlenbeck process over one step), which for ``a*dt << 1``
    equals Euler with ``w`` of per-sample variance ``1/(2 dt)`` (iso) or ``1/dt`` (paper),
    and stays right for any step. The start is drawn from the stationary distribution, so
    there is no settling transient (the filter's time constant ``1/(2 pi n_c v)`` is 2.6 s
    at 20 km/h and 14 s at 1 m/s).

    Left/right: the two tracks' noises are correlated with coefficient ``rho``, so their
    cross-spectrum is ``rho * Gd(n)`` and the magnitude-squared coherence ``rho**2`` at
    every wavenumber.

    Parameters
    ----------
    gd_n0_m3
        Gd at n_ref = 0.1 1/m [m^3] (the class mean for a class road).
    speed_mps
        Constant speed [m/s], > 0.
    n_samples
        Number of samples.
    fs_hz
        Sample rate [Hz].
    rng
        Random generator (draws 2 * (n_samples + 1) normals, in a fixed order).
    convention
        ``"iso"`` or ``"paper"`` (doubled PSD).
    rho
        Left/right noise correlation in [-1, 1].
    n_cut_per_m
        Low-wavenumber cut-off n_c [1/m].

    Returns
    -------
    ndarray, shape (n_samples, 2)
        Left and right heights [m].
    """
    two_sided = 0.5 * psd_factor(convention)  # two-sided PSD of w: 1/2 (iso) or 1 (paper)
    dt = 1.0 / fs_hz
    a = 2.0 * np.pi * n_cut_per_m * speed_mps  # Eq. (8), pole [1/s]
    b = 2.0 * np.pi * N_REF_PER_M * np.sqrt(gd_n0_m3 * speed_mps)  # Eq. (8), gain
    phi = np.exp(-a * dt)
    var_stat = b**2 * two_sided / (2.0 * a)  # stationary variance [m^2]
    sd_step = np.sqrt(var_stat * (1.0 - phi**2))
    e = rng.standard_normal((2, n_samples + 1))
    e[1] = rho * e[0] + np.sqrt(1.0 - rho**2) * e[1]
    out = np.empty((n_samples, 2))
    for j in range(2):
        q0 = np.sqrt(var_stat) * e[j, 0]
        y, _ = signal.lfilter([sd_step], [1.0, -phi], e[j, 1:], zi=[phi * q0])
        out[:, j] = np.concatenate(([q0], y[:-1])) if n_samples > 0 else y
    return out
