"""Roads: ISO 8608 table, Eq. (8) generator (both conventions), rear delay, obstacles.

Statistical tolerances (PSD tests). A Welch PSD estimate scatters like a chi-square; its
1/3-octave band means over a total track length L scatter as 1/sqrt(L). Measured over 6
independent seed sets of exactly the test's configuration:

* low bands, 0.05-0.3 1/m, 1000 km of track sampled every 0.2 m: sigma <= 0.7 %, bias
  <= +1.2 % (aliasing of the 0.2 m sampling near 0.3 1/m, window leakage at 0.05 1/m);
* high bands, 0.3-2 1/m, 60 km of track sampled every 0.025 m: sigma <= 1.9 %.

Against ISO 8608 the bound is 10 %: the Eq. (8) shape sits 4 % below ISO 8608 in the
lowest band (its n_c = 0.011 1/m roll-off), which leaves >= 9 sigma there and >= 5 sigma in
the high bands. Against the exact Eq. (8) PSD the bounds are 4.5 % (low: bias + 5 sigma) and
8 % (high: 4 sigma).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from fieldkit.core.errors import ParameterError, RoadError
from fieldkit.plant.road import (
    ISO8608_CLASSES,
    OBSTACLE_PRESETS,
    ROAD_NAMES,
    ObstacleSpec,
    WheelInputs,
    classify,
    eq8_psd,
    iso8608_psd,
    make_wheel_inputs,
    obstacle_inputs,
    road_class,
    spatial_psd,
    table3_inputs,
)
from tests.plant.road_helpers import band_ratios

# ISO 8608 Table 1, typed in from the standard: class: (mean, lower,
# upper) of Gd(n0) in 1e-6 m^3 at n0 = 0.1 1/m. The module computes these; this is the
# independent reference.
ISO_TABLE = {
    "A": (16, 0, 32),
    "B": (64, 32, 128),
    "C": (256, 128, 512),
    "D": (1024, 512, 2048),
    "E": (4096, 2048, 8192),
    "F": (16384, 8192, 32768),
    "G": (65536, 32768, 131072),
    "H": (262144, 131072, np.inf),
}

V_TEST = 25.0  # [m/s]; the spatial PSD does not depend on speed (checked separately)


def eq8_track_length(convention: str, fs: float, km: float, seeds: range) -> np.ndarray:
    """Independent left/right front tracks of several seeds, stacked as columns."""
    cols = []
    for s in seeds:
        w = make_wheel_inputs(
            "class-d", V_TEST, km * 1e3 / V_TEST, fs_hz=fs, seed=s, convention=convention
        )
        cols.extend([w.q_m[:, 0], w.q_m[:, 1]])
    return np.column_stack(cols)


@pytest.mark.parametrize("convention", ["iso", "paper"])
def test_eq8_psd_matches_iso8608(convention: str) -> None:
    """Welch PSD within 10 % of ISO 8608 (paper: of 2x ISO) over 0.05-2 1/m, slope -2."""
    fac = {"iso": 1.0, "paper": 2.0}[convention]
    # low bands: 4 seeds x 125 km x 2 tracks = 1000 km at dx = 0.2 m (fs = 125 Hz)
    q_lo = eq8_track_length(convention, V_TEST / 0.2, 125.0, range(4))
    c_lo, m_lo, r_lo = band_ratios(q_lo, 0.2, 0.05, 0.3)
    # high bands: 3 seeds x 10 km x 2 tracks = 60 km at dx = 0.025 m (fs = 1 kHz)
    q_hi = eq8_track_length(convention, V_TEST / 0.025, 10.0, range(10, 13))
    c_hi, m_hi, r_hi = band_ratios(q_hi, 0.025, 0.3, 2.0)
    ratio = np.concatenate([r_lo, r_hi]) / fac
    assert np.all(np.abs(ratio - 1.0) < 0.10), ratio
    centres = np.concatenate([c_lo, c_hi])
    slope = np.polyfit(np.log10(centres), np.log10(np.concatenate([m_lo, m_hi])), 1)[0]
    assert abs(slope + 2.0) < 0.1, slope
    # against the exact corrected Eq. (8) PSD: 4 sigma of the measured scatter
    _, _, e_lo = band_ratios(q_lo, 0.2, 0.05, 0.3, lambda n: eq8_psd(n, 1024e-6))
    _, _, e_hi = band_ratios(q_hi, 0.025, 0.3, 2.0, lambda n: eq8_psd(n, 1024e-6))
    assert np.all(np.abs(e_lo / fac - 1.0) < 0.045), e_lo / fac
    assert np.all(np.abs(e_hi / fac - 1.0) < 0.08), e_hi / fac


def test_paper_convention_is_exactly_double_psd() -> None:
    """Same seed: paper heights are sqrt(2) x iso heights, i.e. twice the PSD."""
    iso = make_wheel_inputs("class-c", 5.0, 20.0, seed=7, convention="iso")
    paper = make_wheel_inputs("class-c", 5.0, 20.0, seed=7, convention="paper")
    np.testing.assert_allclose(paper.q_m, np.sqrt(2.0) * iso.q_m, rtol=1e-12, atol=1e-16)


def test_eq8_noise_variance_convention() -> None:
    """Per-sample variance of Eq. (8)'s w: 1/(2 dt) (iso) and 1/dt (paper).

    Recover w from q by inverting Euler's form of Eq. (8),
    w = (q' + 2 pi n_c v q) / (2 pi n_ref sqrt(Gd v)), and compare its variance.
    """
    v, fs, gd = 8.0, 1000.0, ISO8608_CLASSES["D"].gd_n0_m3
    for conv, expected in (("iso", fs / 2.0), ("paper", fs)):
        w = make_wheel_inputs("class-d", v, 200.0, fs_hz=fs, seed=1, convention=conv)
        q, qd = w.q_m[:, 0], w.qdot_mps[:, 0]
        noise = (qd + 2 * np.pi * 0.011 * v * q) / (2 * np.pi * 0.1 * np.sqrt(gd * v))
        # 2e5 samples: the variance estimate scatters 0.3 %; Euler vs exact step is O(a dt)
        assert noise.var() == pytest.approx(expected, rel=0.02)


def test_spatial_profile_independent_of_speed() -> None:
    """Eq. (8) scales with v so that the road is a property of space, not of speed.

    At the same spatial step v/fs the discrete process is the same (pole 2 pi n_c dx, gain
    independent of v), so the same seed gives the same profile at 2 and 20 m/s. (The
    fade-in is set in seconds of travel, so it is off here.)
    """
    dx = 0.05
    slow = make_wheel_inputs("class-d", 2.0, 500.0, fs_hz=2.0 / dx, seed=8, fade_in_s=0.0)
    fast = make_wheel_inputs("class-d", 20.0, 50.0, fs_hz=20.0 / dx, seed=8, fade_in_s=0.0)
    np.testing.assert_allclose(fast.q_m[:, :2], slow.q_m[:, :2], rtol=0, atol=1e-12)
    assert fast.q_m.std() > 1e-3  # not trivially zero


def test_left_right_coherence_constant_rho() -> None:
    """Magnitude-squared coherence of left/right equals rho**2 at every wavenumber."""
    v, fs, rho = 10.0, 200.0, 0.6
    w = make_wheel_inputs("class-d", v, 20e3 / v, fs_hz=fs, seed=3, left_right_coherence=rho)
    n, msc = signal.coherence(w.q_m[:, 0], w.q_m[:, 1], fs=fs / v, nperseg=2000)
    sel = (n >= 0.05) & (n <= 2.0)
    # 400 segments: the MSC estimate scatters ~0.04 per bin, its mean over 390 bins ~0.002
    assert np.mean(msc[sel]) == pytest.approx(rho**2, abs=0.02)
    assert np.all(np.abs(msc[sel] - rho**2) < 0.2)
    indep = make_wheel_inputs("class-d", v, 20e3 / v, fs_hz=fs, seed=3)
    _, msc0 = signal.coherence(indep.q_m[:, 0], indep.q_m[:, 1], fs=fs / v, nperseg=2000)
    assert np.mean(msc0[sel]) < 0.01  # bias of the MSC estimator ~ 1/400


@pytest.mark.parametrize("speed", [4.6, 5.0])  # delay 1000 samples; 920 samples
def test_rear_delay_integer_samples_is_exact(speed: float) -> None:
    """rear(t) == front(t - wheelbase/v) bit for bit when the delay is whole samples."""
    w = make_wheel_inputs("class-d", speed, 10.0, fs_hz=1000.0, seed=2)
    m = round(4.6 * 1000.0 / speed)
    assert np.array_equal(w.q_m[m:, 2:], w.q_m[:-m, :2])
    assert np.array_equal(w.qdot_mps[m:, 2:], w.qdot_mps[:-m, :2])


def test_rear_delay_fractional_is_linear_interpolation() -> None:
    """A fractional delay: rear == the front's linear interpolant at t - wheelbase/v."""
    v, fs = 6.0, 1000.0
    w = make_wheel_inputs("class-d", v, 10.0, fs_hz=fs, seed=4)
    delay = 4.6 / v
    assert (delay * fs) % 1.0 > 0.1  # really fractional (766.67 samples)
    t = w.t_s
    late = t >= delay + 1e-3
    for side in (0, 1):
        expected = np.interp(t[late] - delay, t, w.q_m[:, side])
        # the interpolation weight is computed another way: rounding ~1e-14 m
        np.testing.assert_allclose(w.q_m[late, 2 + side], expected, rtol=0, atol=1e-13)


def test_qdot_is_slope_of_the_interpolant() -> None:
    """qdot[k] = (q[k+1] - q[k]) * fs: the mean of Eq. (8)'s right-hand side over the step."""
    w = make_wheel_inputs("class-d", 5.0, 5.0, fs_hz=500.0, seed=5)
    np.testing.assert_allclose(w.qdot_mps[:-1], np.diff(w.q_m, axis=0) * 500.0, atol=1e-12)


def test_fade_in_is_a_spatial_half_cosine_seen_by_both_axles() -> None:
    """The roughness rises from zero: q = W(t / T) * (the stationary road) at the front
    wheels, the rear wheels see the same faded road a wheelbase later, and past the fade
    the road is the stationary one bit for bit."""
    v, fs, fade = 5.0, 1000.0, 2.0
    raw = make_wheel_inputs("class-d", v, 10.0, fs_hz=fs, seed=6, fade_in_s=0.0)
    w = make_wheel_inputs("class-d", v, 10.0, fs_hz=fs, seed=6, fade_in_s=fade)
    win = 0.5 - 0.5 * np.cos(np.pi * np.clip(w.t_s / fade, 0.0, 1.0))  # closed form
    np.testing.assert_allclose(w.q_m[:, :2], raw.q_m[:, :2] * win[:, None], rtol=0, atol=1e-15)
    m = round(4.6 * fs / v)  # 920 samples
    assert np.all(w.q_m[:m, 2:] == 0.0)  # the rear wheels stand on flat road until then
    assert np.array_equal(w.q_m[m:, 2:], w.q_m[:-m, :2])
    late = w.t_s >= fade + 4.6 / v
    assert np.array_equal(w.q_m[late], raw.q_m[late])
    assert w.q_m[0].tolist() == [0.0, 0.0, 0.0, 0.0]
    assert "fade=2s" in w.road


def test_determinism_same_seed_same_bytes() -> None:
    a = make_wheel_inputs("class-c", 5.0, 5.0, seed=11)
    b = make_wheel_inputs("class-c", 5.0, 5.0, seed=11)
    c = make_wheel_inputs("class-c", 5.0, 5.0, seed=12)
    assert a.q_m.tobytes() == b.q_m.tobytes()
    assert a.qdot_mps.tobytes() == b.qdot_mps.tobytes()
    assert a.q_m.tobytes() != c.q_m.tobytes()


def test_wheel_inputs_plot() -> None:
    import matplotlib as mpl

    mpl.use("Agg")
    import matplotlib.pyplot as plt

    fig = make_wheel_inputs("class-c", 5.0, 2.0).plot()
    ax = fig.axes[0]
    assert [line.get_label() for line in ax.get_lines()] == ["FL", "FR", "RL", "RR"]
    assert ax.get_ylabel() == "q [mm]"
    plt.close(fig)


def test_contract_shapes_and_to_pandas() -> None:
    w = make_wheel_inputs("class-b", 5.0, 2.0, fs_hz=1000.0, seed=0)
    assert w.t_s.shape == (2000,)
    assert w.q_m.shape == w.qdot_mps.shape == (2000, 4)
    assert w.t_s[0] == 0.0
    np.testing.assert_allclose(np.diff(w.t_s), 1e-3, rtol=1e-12)
    np.testing.assert_array_equal(w.speed_mps, 5.0)
    assert w.fs_hz == 1000.0
    assert w.road.startswith("class-B iso seed=0")
    df = w.to_pandas()
    assert list(df.columns) == ["t", "q_fl", "q_fr", "q_rl", "q_rr"]
    np.testing.assert_array_equal(df["q_rr"].to_numpy(), w.q_m[:, 3])
    full = w.to_pandas(include_rates=True)
    assert "qdot_fl" in full.columns
    assert "speed" in full.columns
    assert set(ROAD_NAMES) == {f"class-{c}" for c in "abcdefgh"} | {"obstacle", "obstacle-literal"}


# --- ISO 8608 table and classification -----------------------------------------------


def test_class_table_matches_iso8608() -> None:
    assert list(ISO8608_CLASSES) == list(ISO_TABLE)
    for letter, (mean, lo, hi) in ISO_TABLE.items():
        c = ISO8608_CLASSES[letter]
        assert c.gd_n0_m3 == pytest.approx(mean * 1e-6, rel=1e-12)
        assert c.lower_m3 == pytest.approx(lo * 1e-6, rel=1e-12)
        assert c.upper_m3 == pytest.approx(hi * 1e-6, rel=1e-12)
    assert road_class("class-d") is ISO8608_CLASSES["D"]
    assert road_class("c").letter == "C"


def test_iso8608_psd_power_law() -> None:
    n = np.array([0.05, 0.1, 0.2, 1.0])
    np.testing.assert_allclose(iso8608_psd(n, "D"), 1024e-6 * (n / 0.1) ** -2, rtol=1e-12)
    assert iso8608_psd(0.1, "A") == pytest.approx(16e-6)
    assert iso8608_psd(0.1, 5e-4) == pytest.approx(5e-4)


@pytest.mark.parametrize("letter", list(ISO_TABLE))
def test_classify_exact_psd_at_mean_and_near_bounds(letter: str) -> None:
    mean, lo, hi = (x * 1e-6 for x in ISO_TABLE[letter])
    n = np.linspace(0.01, 3.0, 3000)
    for gd in (mean, lo * 1.01 if lo > 0 else mean / 4, hi * 0.99 if np.isfinite(hi) else mean * 4):
        fit = classify(n, iso8608_psd(n, gd))
        assert fit.road_class.letter == letter
        assert fit.gd_n0_m3 == pytest.approx(gd, rel=1e-9)
        assert fit.waviness == pytest.approx(2.0, abs=1e-9)


def test_classify_free_waviness_and_generated_road() -> None:
    n = np.linspace(0.01, 3.0, 3000)
    fit = classify(n, 1e-4 * (n / 0.1) ** -2.5)
    assert fit.waviness == pytest.approx(2.5, abs=1e-9)
    w = make_wheel_inputs("class-e", 10.0, 2000.0, fs_hz=100.0, seed=9)
    n, g = spatial_psd(w.q_m[:, :2], 0.1, segment_m=200.0)  # dx = v / fs = 0.1 m
    n_ref, g_ref = signal.welch(w.q_m[:, :2], fs=10.0, nperseg=2000, axis=0)
    np.testing.assert_array_equal(g, g_ref)
    np.testing.assert_array_equal(n, n_ref)
    fit = classify(n[1:], g[1:].mean(axis=1))
    assert fit.road_class.letter == "E"
    assert fit.gd_n0_m3 == pytest.approx(4096e-6, rel=0.1)


# --- obstacles ---------------------------------------------------------------------------


def test_literal_obstacle_is_the_papers_text() -> None:
    w = make_wheel_inputs("obstacle-literal", 1.0, 20.0, fs_hz=1000.0)
    spec = OBSTACLE_PRESETS["literal"]
    assert (spec.shape, spec.height_m, spec.length_m, spec.side) == ("cosine", 0.1, 5.0, "both")
    assert w.q_m.max() == pytest.approx(0.1, abs=1e-9)
    np.testing.assert_array_equal(w.q_m[:, 0], w.q_m[:, 1])  # both sides
    on = w.t_s[w.q_m[:, 0] > 0.0]
    # 1 m ahead of the front axle, 5 m long, at 1 m/s: from 1 s to 6 s (+- one sample)
    assert on[0] == pytest.approx(1.0, abs=2e-3)
    assert on[-1] == pytest.approx(6.0, abs=2e-3)


def test_default_obstacle_is_the_one_sided_fast_bump() -> None:
    """ "obstacle": 1-cos 0.1 m x 5 m under the left wheels; Table 3 at 10 m/s for 20 s."""
    w = make_wheel_inputs("obstacle", 10.0, 20.0, fs_hz=1000.0)
    assert w.q_m[:, [1, 3]].max() == 0.0  # nothing under the right wheels
    assert w.q_m[:, 0].max() == pytest.approx(0.1, abs=1e-6)
    on = w.t_s[w.q_m[:, 0] > 0.0]
    # 10 m ahead, 5 m long, at 10 m/s: from 1 s to 1.5 s (+- one sample)
    assert on[0] == pytest.approx(1.0, abs=2e-3)
    assert on[-1] - on[0] == pytest.approx(0.5, abs=2e-3)
    on_rear = w.t_s[w.q_m[:, 2] > 0.0]
    assert on_rear[0] - on[0] == pytest.approx(0.46, abs=2e-3)  # wheelbase / v
    t3 = table3_inputs()
    assert t3.q_m.tobytes() == w.q_m.tobytes()
    assert t3.duration_s == 20.0
    assert table3_inputs("obstacle-literal").speed_mps[0] == 1.0


def test_plateau_geometry_height_length_side() -> None:
    spec = OBSTACLE_PRESETS["plateau"]
    w = obstacle_inputs("plateau", 1.0, 20.0, fs_hz=1000.0)
    assert w.q_m[:, [1, 3]].max() == 0.0  # nothing under the right wheels
    assert w.q_m[:, 0].max() == pytest.approx(spec.height_m, abs=1e-12)
    top = w.t_s[w.q_m[:, 0] >= spec.height_m - 1e-12]
    assert top[-1] - top[0] == pytest.approx(spec.length_m, abs=2e-3)  # flat top, 5 m at 1 m/s
    on = w.t_s[w.q_m[:, 0] > 0.0]
    assert on[-1] - on[0] == pytest.approx(spec.total_length_m, abs=2e-3)
    # rear left crosses it wheelbase/v later
    on_rear = w.t_s[w.q_m[:, 2] > 0.0]
    assert on_rear[0] - on[0] == pytest.approx(4.6, abs=2e-3)


@pytest.mark.parametrize("name", list(OBSTACLE_PRESETS))
def test_obstacle_qdot_and_rear_delay(name: str) -> None:
    spec = OBSTACLE_PRESETS[name]
    fs = 2000.0
    w = obstacle_inputs(spec, duration_s=12.0, fs_hz=fs)
    v = spec.nominal_speed_mps
    # qdot is the exact derivative: compare with a central difference. Its error is
    # largest where q'' jumps (ramp ends), up to |q''|max * dt / 4 with
    # |q''|max = h/2 k^2 v^2 (k = pi/ramp or 2 pi/length); allow |q''|max * dt.
    k = np.pi / spec.ramp_m if spec.shape == "plateau" else 2 * np.pi / spec.length_m
    qdd_max = 0.5 * spec.height_m * k**2 * v**2
    central = (w.q_m[2:] - w.q_m[:-2]) * fs / 2.0
    np.testing.assert_allclose(w.qdot_mps[1:-1], central, rtol=0, atol=qdd_max / fs)
    assert np.abs(w.qdot_mps).max() == pytest.approx(0.5 * spec.height_m * k * v, rel=1e-3)
    # rear(t) = front(t - wheelbase/v): front is analytic, so interpolation error only
    delay = 4.6 / v
    late = w.t_s >= delay
    for side in (0, 1):
        expected = np.interp(w.t_s[late] - delay, w.t_s, w.q_m[:, side])
        np.testing.assert_allclose(w.q_m[late, 2 + side], expected, atol=1e-4 * spec.height_m)
    assert w.q_m.max() == pytest.approx(spec.height_m, rel=1e-3)


def test_obstacle_speed_defaults_to_nominal() -> None:
    fast = obstacle_inputs("fast-bump", duration_s=5.0)
    np.testing.assert_array_equal(fast.speed_mps, 10.0)
    slow = obstacle_inputs("fast-bump", 1.0, 5.0)
    np.testing.assert_array_equal(slow.speed_mps, 1.0)


# --- errors --------------------------------------------------------------------------------


def test_unknown_names_list_valid_ones() -> None:
    with pytest.raises(ParameterError, match=r"unknown road 'class-z'.*class-a.*obstacle"):
        make_wheel_inputs("class-z", 5.0, 1.0)
    with pytest.raises(ParameterError, match=r"unknown road convention 'simulink'.*iso, paper"):
        make_wheel_inputs("class-d", 5.0, 1.0, convention="simulink")
    with pytest.raises(ParameterError, match=r"unknown obstacle preset 'stone'.*plateau"):
        obstacle_inputs("stone")
    with pytest.raises(ParameterError, match=r"unknown ISO 8608 road class 'Z'.*A, B"):
        road_class("Z")
    with pytest.raises(ParameterError, match=r"unknown obstacle side"):
        ObstacleSpec(side="middle")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed_mps": 0.0}, r"speed must be a finite number > 0 m/s, got 0.0"),
        ({"speed_mps": -3.0}, r"speed must be"),
        ({"speed_mps": float("nan")}, r"speed must be"),
        ({"duration_s": 0.0}, r"duration must be a finite number > 0 s"),
        ({"duration_s": 1e-4}, r"fewer than 2 samples"),
        ({"fs_hz": -1.0}, r"sample rate must be > 0 Hz"),
        ({"left_right_coherence": 1.5}, r"left_right_coherence must be in \[-1, 1\]"),
    ],
)
def test_bad_run_arguments_raise_road_error(kwargs: dict[str, float], match: str) -> None:
    args: dict[str, float] = {"speed_mps": 5.0, "duration_s": 1.0} | kwargs
    with pytest.raises(RoadError, match=match):
        make_wheel_inputs(
            "class-d",
            args.pop("speed_mps"),
            args.pop("duration_s"),
            **args,  # type: ignore[arg-type]
        )


def test_obstacle_bad_speed_and_spec() -> None:
    with pytest.raises(RoadError, match=r"obstacle: speed must be"):
        make_wheel_inputs("obstacle", 0.0, 20.0)
    with pytest.raises(RoadError, match=r"a plateau needs ramp_m > 0"):
        ObstacleSpec(ramp_m=0.0)
    with pytest.raises(RoadError, match=r"ramp_m must be 0 for a cosine bump"):
        ObstacleSpec(shape="cosine")


def test_wheel_inputs_validates_its_arrays() -> None:
    t = np.arange(10) / 100.0
    z = np.zeros((10, 4))
    with pytest.raises(RoadError, match=r"q_m has shape \(10, 3\), expected \(10, 4\)"):
        WheelInputs(t, np.zeros((10, 3)), z, np.ones(10), "x", 100.0)
    bad = z.copy()
    bad[3, 1] = np.nan
    with pytest.raises(RoadError, match=r"qdot_mps holds NaN"):
        WheelInputs(t, z, bad, np.ones(10), "x", 100.0)
    with pytest.raises(RoadError, match=r"uniform at 1/fs_hz"):
        WheelInputs(t, z, z, np.ones(10), "x", 50.0)
