"""Road sections: PSD (both conventions), lateral coherence model, driving over a section.

Statistical tolerances (PSD tests) follow the reasoning of ``test_road.py``: band means of a
Welch estimate scatter as 1/sqrt(track length). Measured over 6 independent seed sets of
the test configuration: low bands (0.05-0.3 1/m, 1000 km at
dx = 0.2 m) sigma <= 0.9 %; high bands (0.3-2 1/m, 60 km at dx = 0.05 m) sigma <= 1.5 %.
Spectral synthesis is band-limited, so there is no aliasing bias. The bound against ISO
8608 is 10 % (the section's n_c roll-off is 4 % below ISO 8608 at 0.05 1/m), against the
exact section PSD 4 % (low) and 8 % (high), >= 4 sigma. The coherence estimate (8 sections
of 5 km, band means) scatters <= 0.022 (1 sigma, same measurement); its bound is 0.09.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import integrate, interpolate, signal

from fieldkit.core.errors import RoadError
from fieldkit.plant.road.iso import eq8_psd, third_octave_means
from fieldkit.plant.road.section import Coherence, RoadSection, drive_section
from tests.plant.road_helpers import band_ratios


def profiles(convention: str, dx: float, km: float, seeds: range) -> np.ndarray:
    """One track (y = +0.95 m) per seed, sections of ``km`` km, stacked as columns."""
    cols = []
    for s in seeds:
        sec = RoadSection.generate(
            "D", km * 1e3, dx, seed=s, convention=convention, n_lateral_waves=1
        )
        cols.append(sec.profile(0.95))
    return np.column_stack(cols)


@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_section_psd_matches_iso8608(convention: str) -> None:
    fac = {"iso": 1.0, "paper": 2.0}[convention]
    z_lo = profiles(convention, 0.2, 50.0, range(20))  # 1000 km
    c_lo, m_lo, r_lo = band_ratios(z_lo, 0.2, 0.05, 0.3)
    z_hi = profiles(convention, 0.05, 5.0, range(100, 112))  # 60 km
    c_hi, m_hi, r_hi = band_ratios(z_hi, 0.05, 0.3, 2.0)
    ratio = np.concatenate([r_lo, r_hi]) / fac
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio
    slope = np.polyfit(
        np.log10(np.concatenate([c_lo, c_hi])), np.log10(np.concatenate([m_lo, m_hi])), 1
    )[0]
    assert abs(slope + 2.0) < 0.1, slope

    def exact(n: np.ndarray) -> np.ndarray:
        return eq8_psd(n, 1024e-6, convention=convention)

    _, _, e_lo = band_ratios(z_lo, 0.2, 0.05, 0.3, exact)
    _, _, e_hi = band_ratios(z_hi, 0.05, 0.3, 2.0, exact)
    assert np.all(np.abs(e_lo - 1.0) < 0.04), e_lo
    assert np.all(np.abs(e_hi - 1.0) < 0.08), e_hi


def test_isotropic_coherence_closed_form_against_quadrature() -> None:
    """x K1(x) equals the lateral integral of an isotropic |k|^-3 surface's 2-D PSD."""
    coh = Coherence()
    for n in (0.02, 0.1, 0.5, 2.0):
        for b in (0.05, 0.5, 1.9):
            # integral_0^inf (n^2+m^2)^-1.5 cos(2 pi m B) dm / integral_0^inf (n^2+m^2)^-1.5 dm
            num, _ = integrate.quad(
                lambda m, n=n: (n * n + m * m) ** -1.5, 0, np.inf, weight="cos", wvar=2 * np.pi * b
            )
            den = 1.0 / n**2
            assert coh.gamma(n, b) == pytest.approx(num / den, rel=1e-6, abs=1e-9)
    assert coh.gamma(0.3, 0.0) == 1.0
    mixed = Coherence(rho=0.4, lateral_scale=2.0)
    assert mixed.gamma(0.5, 1.9) == pytest.approx(0.4 + 0.6 * coh.gamma(0.25, 1.9), rel=1e-12)
    assert mixed.gamma(1e3, 1.9) == pytest.approx(0.4, abs=1e-12)


@pytest.mark.parametrize(
    "coh", [Coherence(), Coherence(rho=0.5), Coherence(lateral_scale=3.0)], ids=str
)
def test_section_left_right_coherence_matches_model(coh: Coherence) -> None:
    """Normalised real cross-spectrum of the two wheel tracks equals gamma(n, track)."""
    dx, track = 0.05, 1.9
    sxy, sxx, syy = 0.0, 0.0, 0.0
    for s in range(8):
        sec = RoadSection.generate("D", 5000.0, dx, seed=s, coherence=coh)
        zl, zr = sec.profile(track / 2), sec.profile(-track / 2)
        n, pxy = signal.csd(zl, zr, fs=1 / dx, nperseg=round(100 / dx))
        _, pxx = signal.welch(zl, fs=1 / dx, nperseg=round(100 / dx))
        _, pyy = signal.welch(zr, fs=1 / dx, nperseg=round(100 / dx))
        sxy, sxx, syy = sxy + pxy.real, sxx + pxx, syy + pyy
    g_est = sxy / np.sqrt(sxx * syy)
    model = coh.gamma(n, track)
    gd = eq8_psd(np.maximum(n, 1e-9), 1.0)
    # compare gd-weighted band means (the model varies inside a band)
    _, est_b = third_octave_means(n, g_est * gd, 0.05, 2.0)
    _, mod_b = third_octave_means(n, model * gd, 0.05, 2.0)
    _, gd_b = third_octave_means(n, gd, 0.05, 2.0)
    # 40 km of track pairs: the band estimate scatters <= 0.022 (1 sigma, measured): 4 sigma
    np.testing.assert_allclose(est_b / gd_b, mod_b / gd_b, atol=0.09)


def test_section_determinism() -> None:
    a = RoadSection.generate("C", 100.0, 0.05, seed=5)
    b = RoadSection.generate("C", 100.0, 0.05, seed=5)
    c = RoadSection.generate("C", 100.0, 0.05, seed=6)
    assert a.profile(0.9).tobytes() == b.profile(0.9).tobytes()
    assert a.profile(0.9).tobytes() != c.profile(0.9).tobytes()
    wa = drive_section(a, 4.0, 1.0, 0.1, duration_s=10.0)
    wb = drive_section(b, 4.0, 1.0, 0.1, duration_s=10.0)
    assert wa.q_m.tobytes() == wb.q_m.tobytes()


@pytest.fixture(scope="module")
def section() -> RoadSection:
    return RoadSection.generate("D", 300.0, 0.02, seed=3)


def test_drive_samples_the_section_profiles(section: RoadSection) -> None:
    """At v*dt = dx the wheels land on grid points: q equals the profiles exactly."""
    fs, dx = 1000.0, section.dx_m
    start, lat, wb = 40 * dx, 0.13, 230 * dx  # wheelbase 4.6 m = 230 grid steps
    w = drive_section(section, dx * fs, start, lat, fs, duration_s=10.0, wheelbase_m=wb)
    j0 = round(start / dx)
    k = np.arange(w.n)
    for col, y, shift in ((0, 0.95 + lat, 230), (1, -0.95 + lat, 230), (2, 0.95 + lat, 0)):
        np.testing.assert_allclose(
            w.q_m[:, col], section.profile(y)[j0 + shift + k], rtol=0, atol=1e-12
        )


def test_lateral_offset_moves_the_tracks(section: RoadSection) -> None:
    a = drive_section(section, 4.0, 10.0, 0.0, duration_s=20.0)
    b = drive_section(section, 4.0, 10.0, 0.25, duration_s=20.0)
    c = drive_section(section, 4.0, 10.0, 0.25, duration_s=20.0, track_m=1.9 + 0.5)
    assert not np.allclose(a.q_m, b.q_m)
    # a 0.25 m shift to the left puts the right track of b where c's right track is
    np.testing.assert_allclose(
        b.q_m[:, 1],
        drive_section(section, 4.0, 10.0, 0.0, duration_s=20.0, track_m=1.9 - 0.5).q_m[:, 1],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        c.q_m[:, 0], drive_section(section, 4.0, 10.0, 0.5, duration_s=20.0).q_m[:, 0], atol=1e-15
    )


@pytest.mark.parametrize("speed", [4.6, 15 / 3.6])  # delay 1000 samples; 1104 samples
def test_section_rear_delay(section: RoadSection, speed: float) -> None:
    fs = 1000.0
    w = drive_section(section, speed, 5.0, 0.0, fs, duration_s=30.0)
    m = round(4.6 * fs / speed)
    # the same spline at x and x - wheelbase: equal to the rounding of the positions
    np.testing.assert_allclose(w.q_m[m:, 2:], w.q_m[:-m, :2], rtol=0, atol=1e-12)


def test_section_rear_delay_fractional_against_independent_spline(section: RoadSection) -> None:
    fs, v = 1000.0, 6.0  # 766.67 samples
    w = drive_section(section, v, 5.0, 0.0, fs, duration_s=20.0)
    z = section.profile(0.95)
    x = np.arange(z.size + 1) * section.dx_m
    spl = interpolate.make_interp_spline(x, np.append(z, z[0]), k=3, bc_type="periodic")
    x_rear = 5.0 + v * w.t_s
    np.testing.assert_allclose(w.q_m[:, 2], spl(x_rear), rtol=0, atol=1e-10)
    np.testing.assert_allclose(w.q_m[:, 0], spl(x_rear + 4.6), rtol=0, atol=1e-10)


def test_varying_speed_positions_and_qdot(section: RoadSection) -> None:
    fs = 10000.0  # 0.5 mm steps: the section holds wavelengths down to 2 dx = 0.04 m
    t = np.arange(100000) / fs
    v = 4.0 + np.sin(3.0 * t)  # [m/s]
    w = drive_section(section, v, 2.0, 0.0, fs)
    np.testing.assert_array_equal(w.speed_mps, v)
    x_rear = 2.0 + 4.0 * t + (1.0 - np.cos(3.0 * t)) / 3.0  # closed-form integral of v
    spl = section.track_spline(0.95)
    # trapezoidal distance error <= T dt^2 max|v''| / 12 = 10 * 1e-8 * 9 / 12 < 1e-7 m,
    # times a slope |dq/dx| < 1
    np.testing.assert_allclose(w.q_m[:, 2], spl(x_rear), rtol=0, atol=1e-7)
    np.testing.assert_allclose(w.q_m[:, 0], spl(x_rear + 4.6), rtol=0, atol=1e-7)
    # qdot = dq/dt. The central difference of a wave of wavelength >= 0.04 m sampled every
    # <= 0.5 mm is low by (k h)^2 / 6 <= 0.4 %.
    central = (w.q_m[2:] - w.q_m[:-2]) * fs / 2
    scale = np.abs(w.qdot_mps).max()
    np.testing.assert_allclose(w.qdot_mps[1:-1], central, rtol=0, atol=5e-3 * scale)


def test_section_errors(section: RoadSection) -> None:
    with pytest.raises(RoadError, match=r"the run covers 250.00\.\.304\.60 m .* 0\.\.300 m"):
        drive_section(section, 5.0, 250.0, duration_s=10.0)
    with pytest.raises(RoadError, match=r"a constant speed needs duration_s"):
        drive_section(section, 5.0, 0.0)
    with pytest.raises(RoadError, match=r"constant speed must be > 0 m/s"):
        drive_section(section, 0.0, 0.0, duration_s=1.0)
    with pytest.raises(RoadError, match=r"finite, >= 0 m/s"):
        drive_section(section, np.array([1.0, -1.0, 1.0]), 0.0)
    with pytest.raises(RoadError, match=r"speed profile has 3 samples but duration_s"):
        drive_section(section, np.ones(3), 0.0, duration_s=1.0)
    with pytest.raises(RoadError, match=r"rho must be in \[0, 1\]"):
        Coherence(rho=1.2)
    with pytest.raises(RoadError, match=r"gives < 16 samples"):
        RoadSection.generate("D", 0.1, 0.02)


def test_section_to_pandas(section: RoadSection) -> None:
    df = section.to_pandas()
    assert list(df.columns) == ["x", "z_y+0.950", "z_y-0.950"]
    assert df.shape == (15000, 3)
    np.testing.assert_array_equal(df["z_y+0.950"].to_numpy(), section.profile(0.95))
