"""A spatial road section that many runs drive over (the field trial of paper section 3.2).

A :class:`RoadSection` is a fixed, seeded random surface ``z(x, y)`` [m] whose profiles have
Eq. (8)'s PSD shape and whose lateral coherence follows :class:`Coherence`; it is held in
spectral form, so a profile at any lateral position is exact. :func:`drive_section` samples
it under the four wheels of one run. The model and its synthesis: ``docs/plant.md``
("Road sections")."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from numpy.typing import NDArray
from scipy import interpolate, special

from fieldkit.core.errors import RoadError
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.iso import N_CUT_PER_M, eq8_psd, psd_factor, road_class

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Coherence:
    """Coherence of two parallel profile lines ``B`` metres apart.

    ``gamma(n, B) = rho + (1 - rho) * g(2 pi n B / lateral_scale)``, ``g(u) = u K1(u)``.

    ``g`` is the exact coherence of a homogeneous, isotropic surface whose profiles have
    ISO 8608's waviness 2 (2-D PSD ~ |k|^-3; Dodds & Robson 1973): the cross-spectrum of two
    lines is the integral of the 2-D PSD against ``cos(2 pi m B)`` over the lateral
    wavenumber m, which for |k|^-3 is ``2 pi n B K1(2 pi n B)`` times the line PSD. It
    falls from 1 at long wavelengths to 0 for ``n >> 1/(2 pi B)``. ``lateral_scale``
    stretches the surface sideways (> 1: more correlated across, < 1: less); ``rho`` adds a
    share of the PSD that is common to the whole width (e.g. a farm track's undulation), a
    coherence floor at every wavenumber. Both parts are valid surfaces, so the mixture is
    one too (the coherence matrix of any set of lines is positive semi-definite).

    ``gamma`` is the normalised (real) cross-spectrum; the magnitude-squared coherence that
    :func:`scipy.signal.coherence` estimates is ``gamma**2``.

    Attributes
    ----------
    rho
        Common share in [0, 1] (1: the same profile across the whole width).
    lateral_scale
        Lateral stretch of the isotropic part, > 0 (1: isotropic).
    """

    rho: float = 0.0
    lateral_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.rho <= 1.0:
            raise RoadError(f"Coherence: rho must be in [0, 1], got {self.rho}")
        if not (np.isfinite(self.lateral_scale) and self.lateral_scale > 0.0):
            raise RoadError(f"Coherence: lateral_scale must be > 0, got {self.lateral_scale}")

    def gamma(self, n_per_m: FloatArray | float, separation_m: FloatArray | float) -> FloatArray:
        """Coherence at spatial frequency ``n`` [1/m] between lines ``B`` [m] apart."""
        u = 2.0 * np.pi * np.abs(np.asarray(n_per_m)) * np.abs(np.asarray(separation_m))
        u = u / self.lateral_scale
        safe = np.where(u > 0.0, u, 1.0)
        g = np.where(u > 0.0, safe * special.k1(safe), 1.0)
        g = np.where(u > 700.0, 0.0, g)  # K1 underflows; the limit is 0
        return np.asarray(self.rho + (1.0 - self.rho) * g, dtype=np.float64)


@dataclass(frozen=True)
class RoadSection:
    """A seeded road section: a random surface z(x, y) over a distance.

    Build one with :meth:`generate`; sample a track with :meth:`profile`; drive it with
    :func:`drive_section`. The surface is held in its spectral form (see the module
    docstring), so a profile at any lateral position is exact, not interpolated.

    Attributes
    ----------
    n_x
        Number of longitudinal samples N.
    dx_m
        Longitudinal spacing [m]; the section covers ``[0, N dx)`` and is periodic.
    amp
        (F,) spectral amplitude ``sqrt(N Gd(n_m) / (4 dx))`` at ``n_m = m / (N dx)``.
    common
        (F,) complex normal coefficients of the part common to the whole width.
    waves
        (F, M) complex normal coefficients of the M lateral waves of the isotropic part.
    m_lat
        (F, M) their lateral wavenumbers [1/m] (already divided by ``lateral_scale``).
    coherence
        The model the surface was drawn from.
    description
        E.g. ``"section class-D iso seed=3 L=300m"``.
    track_m
        Nominal track width, the default for :func:`drive_section` [m].
    """

    n_x: int
    dx_m: float
    amp: FloatArray
    common: NDArray[np.complex128]
    waves: NDArray[np.complex128]
    m_lat: FloatArray
    coherence: Coherence
    description: str
    track_m: float
    _cache: dict[float, interpolate.CubicSpline] = field(
        default_factory=dict, init=False, repr=False, compare=False
    )

    @property
    def length_m(self) -> float:
        """Section length L [m]."""
        return self.n_x * self.dx_m

    @property
    def x_m(self) -> FloatArray:
        """(N,) longitudinal grid [m], ``0, dx, ..., L - dx``."""
        return np.arange(self.n_x, dtype=np.float64) * self.dx_m

    @classmethod
    def generate(
        cls,
        road: str = "D",
        length_m: float = 300.0,
        dx_m: float = 0.02,
        *,
        seed: int = 0,
        convention: str = "iso",
        coherence: Coherence | None = None,
        track_m: float = 1.9,
        n_lateral_waves: int = 16,
        n_cut_per_m: float = N_CUT_PER_M,
    ) -> RoadSection:
        """Draw a section (see the module docstring for the model).

        Parameters
        ----------
        road
            ISO 8608 class (``"D"``, ``"class-d"``); its mean Gd(n0) is used.
        length_m
            Section length L [m] (a 50 s run at 15 km/h covers 208 m).
        dx_m
            Longitudinal spacing [m] (0.02 m resolves up to 25 1/m).
        seed
            Seed of :func:`numpy.random.default_rng`; same seed, same bytes.
        convention
            ``"iso"`` or ``"paper"`` (doubled PSD).
        coherence
            Lateral coherence model; default isotropic (``Coherence()``).
        track_m
            Nominal track width [m], the default for :func:`drive_section`.
        n_lateral_waves
            Lateral waves M per longitudinal wavenumber (more: closer to Gaussian, slower).
        n_cut_per_m
            Low-wavenumber cut-off n_c of the PSD [1/m] (Eq. 8's 0.011); 0 gives the bare
            ISO 8608 power law. The mean is zero either way.
        """
        coh = Coherence() if coherence is None else coherence
        fac = psd_factor(convention)
        cls_ = road_class(road)
        if not (length_m > 0.0 and dx_m > 0.0 and track_m > 0.0):
            raise RoadError("RoadSection: length_m, dx_m and track_m must be > 0 [m]")
        if n_lateral_waves < 1:
            raise RoadError("RoadSection: n_lateral_waves must be >= 1")
        n_x = round(length_m / dx_m)
        if n_x < 16:
            raise RoadError(f"RoadSection: {length_m} m at dx={dx_m} m gives < 16 samples")
        n_freq = n_x // 2 + 1
        nu = np.arange(n_freq) / (n_x * dx_m)
        gd = np.zeros(n_freq)
        gd[1:] = eq8_psd(nu[1:], cls_.gd_n0_m3, convention="iso", n_cut_per_m=n_cut_per_m) * fac
        if n_x % 2 == 0:
            gd[-1] = 0.0  # the Nyquist bin would need its own (real) scaling; it carries ~0
        # One-sided PSD: E|X_m|^2 = N Gd(n_m) / (2 dx); X = amp * c with E|c|^2 = 2.
        amp = np.sqrt(n_x * gd / (4.0 * dx_m))
        rng = np.random.default_rng(seed)
        shape = (n_freq, n_lateral_waves)
        common = rng.standard_normal(n_freq) + 1j * rng.standard_normal(n_freq)
        waves = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
        # Lateral wavenumbers from p(m | n) = n^2 / (2 (n^2 + m^2)^1.5), the isotropic
        # |k|^-3 surface's lateral spread at longitudinal n; inverse CDF of
        # F(m) = (1 + m / sqrt(n^2 + m^2)) / 2. E[cos(2 pi m B)] = g(2 pi n B).
        s = np.clip(2.0 * rng.random(shape) - 1.0, -1.0 + 1e-12, 1.0 - 1e-12)
        m_lat = nu[:, None] * s / np.sqrt(1.0 - s**2) / coh.lateral_scale
        desc = f"section class-{cls_.letter} {convention} seed={seed} L={n_x * dx_m:g}m"
        return cls(n_x, float(dx_m), amp, common, waves, m_lat, coh, desc, float(track_m))

    def profile(self, y_m: float) -> FloatArray:
        """(N,) heights along the section at lateral position ``y_m`` [m] (left +)."""
        rho = self.coherence.rho
        lateral = np.exp(2j * np.pi * self.m_lat * float(y_m))
        iso = np.einsum("fm,fm->f", self.waves, lateral) / np.sqrt(self.waves.shape[1])
        spec = self.amp * (np.sqrt(rho) * self.common + np.sqrt(1.0 - rho) * iso)
        return np.asarray(np.fft.irfft(spec, n=self.n_x))

    def track_spline(self, y_m: float) -> interpolate.CubicSpline:
        """Periodic cubic spline of :meth:`profile` at ``y_m`` over x in [0, L] (cached)."""
        key = round(float(y_m), 12)
        spl = self._cache.get(key)
        if spl is None:
            z = self.profile(y_m)
            xs = np.arange(self.n_x + 1) * self.dx_m
            spl = interpolate.CubicSpline(xs, np.append(z, z[0]), bc_type="periodic")
            self._cache[key] = spl
        return spl

    def to_pandas(self, y_m: tuple[float, ...] | None = None) -> pd.DataFrame:
        """Table with column ``x`` [m] and one profile column ``z_y{y:+.3f}`` [m] per lateral
        position (default: the two nominal tracks, ``+-track_m/2``)."""
        ys = (self.track_m / 2, -self.track_m / 2) if y_m is None else y_m
        cols = {"x": self.x_m} | {f"z_y{yy:+.3f}": self.profile(yy) for yy in ys}
        frame = pd.DataFrame(cols)
        frame.attrs["section"] = self.description
        return frame


def drive_section(
    section: RoadSection,
    speed_mps: float | FloatArray,
    start_m: float = 0.0,
    lateral_offset_m: float = 0.0,
    fs_hz: float = 1000.0,
    *,
    duration_s: float | None = None,
    wheelbase_m: float = 4.6,
    track_m: float | None = None,
) -> WheelInputs:
    """Wheel inputs of one run over a section.

    Parameters
    ----------
    section
        The section.
    speed_mps
        Constant speed [m/s] (then ``duration_s`` is required), or the (n,) ground speed at
        each output sample [m/s], >= 0 (the run then lasts ``n / fs_hz`` s).
    start_m
        Rear-axle position along the section at t = 0 [m], >= 0 (the front axle is
        ``wheelbase_m`` further on).
    lateral_offset_m
        Sideways shift of both wheel tracks [m], positive to the left.
    fs_hz
        Sample rate [Hz].
    duration_s
        Run length [s] for a constant speed.
    wheelbase_m
        Axle distance [m].
    track_m
        Track width [m]; default the section's.

    Notes
    -----
    The distance travelled is the trapezoidal integral of the speed. The rear wheels sample
    the same track spline as the front ones at ``x_front - wheelbase_m``, so at constant
    speed ``rear(t) = front(t - wheelbase/v)`` to rounding of the position (~1e-13 m).
    ``qdot`` is the spline's exact slope times the speed.

    Raises
    ------
    RoadError
        Bad speed or duration, or a run that leaves the section.
    """
    trk = section.track_m if track_m is None else float(track_m)
    if np.ndim(speed_mps) == 0:
        v0 = float(speed_mps)
        if duration_s is None:
            raise RoadError(f"{section.description}: a constant speed needs duration_s [s]")
        if not (np.isfinite(duration_s) and duration_s > 0.0 and fs_hz > 0.0):
            raise RoadError(f"{section.description}: duration_s and fs_hz must be > 0")
        if not (np.isfinite(v0) and v0 > 0.0):
            raise RoadError(f"{section.description}: constant speed must be > 0 m/s, got {v0}")
        v = np.full(round(duration_s * fs_hz), v0)
    else:
        v = np.asarray(speed_mps, dtype=np.float64)
        if duration_s is not None and round(duration_s * fs_hz) != v.size:
            raise RoadError(
                f"{section.description}: speed profile has {v.size} samples but duration_s "
                f"* fs_hz = {duration_s * fs_hz:g}; give one or make them agree"
            )
    if v.ndim != 1 or v.size < 2 or not np.all(np.isfinite(v)) or np.any(v < 0.0):
        raise RoadError(
            f"{section.description}: speed profile must be 1-D, >= 2 samples, finite, >= 0 m/s"
        )
    if np.all(v == v[0]):  # constant speed: v t, free of the cumulative sum's rounding
        dist = v[0] * (np.arange(v.size) / fs_hz)
    else:  # trapezoidal integral of the speed
        dist = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs_hz)))
    x_rear = start_m + dist
    x_front = x_rear + wheelbase_m
    if start_m < 0.0 or x_front[-1] > section.length_m:
        raise RoadError(
            f"{section.description}: the run covers {start_m:.2f}..{x_front[-1]:.2f} m "
            f"(rear axle at start to front axle at end) but the section is "
            f"0..{section.length_m:g} m; use a smaller start_m, a shorter run or a longer "
            "section"
        )
    q = np.empty((v.size, 4))
    qdot = np.empty((v.size, 4))
    for side, y in ((0, trk / 2 + lateral_offset_m), (1, -trk / 2 + lateral_offset_m)):
        spl = section.track_spline(y)
        dspl = spl.derivative()
        for axle, x in ((0, x_front), (2, x_rear)):
            q[:, axle + side] = spl(x)
            qdot[:, axle + side] = dspl(x) * v
    t = np.arange(v.size) / fs_hz
    desc = (
        f"{section.description} start={start_m:.2f}m lat={lateral_offset_m:+.3f}m "
        f"v={v.mean():.3f}m/s"
    )
    return WheelInputs(t, q, qdot, v.copy(), desc, float(fs_hz))
