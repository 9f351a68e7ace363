"""Roads by name: :func:`make_wheel_inputs`, one run at constant speed (ISO 8608 class roads
through the corrected Eq. (8), and Table 3's obstacles).

The engine, the CLI and the campaign use this module. Corner order is FL, FR, RL, RR; the
rear axle sees the front axle's profile ``wheelbase`` metres later, at constant speed
exactly ``wheelbase / v`` s later. Class roads fade in over :data:`FADE_IN_S` of travel
(``docs/plant.md``, "The fade-in")."""

from __future__ import annotations

import numpy as np

from fieldkit.core.errors import RoadError, unknown_name
from fieldkit.plant.road.inputs import WheelInputs
from fieldkit.plant.road.iso import ISO8608_CLASSES, eq8_tracks, psd_factor, road_class
from fieldkit.plant.road.obstacle import (
    DEFAULT_OBSTACLE,
    OBSTACLE_PRESETS,
    _check_run,
    obstacle_inputs,
)

__all__ = ["CLASS_ROADS", "FADE_IN_S", "ROAD_NAMES", "make_wheel_inputs"]

CLASS_ROADS: tuple[str, ...] = tuple(f"class-{c.lower()}" for c in ISO8608_CLASSES)
ROAD_NAMES: tuple[str, ...] = (*CLASS_ROADS, "obstacle", "obstacle-literal")
"""Valid road names for :func:`make_wheel_inputs` and the CLI."""
FADE_IN_S = 2.0
"""Default fade-in of the class roads [s of travel], the campaign's lead-in ramp too.

The vehicle starts at rest on a flat road and an Eq. (8) road is stationary from its first
sample, so the roughness rises from zero along the road: a half-cosine window in space over
``speed * FADE_IN_S`` metres from where the front wheels stand at t = 0; the rear wheels
read the same faded road a wheelbase later (``docs/plant.md``, "The fade-in")."""


def make_wheel_inputs(
    road: str,
    speed_mps: float,
    duration_s: float,
    *,
    fs_hz: float = 1000.0,
    seed: int = 0,
    convention: str = "iso",
    wheelbase_m: float = 4.6,
    track_m: float = 1.9,
    left_right_coherence: float = 0.0,
    fade_in_s: float = FADE_IN_S,
) -> WheelInputs:
    """Wheel inputs of one run at constant speed, by road name.

    Parameters
    ----------
    road
        ``"class-a"`` .. ``"class-h"``: ISO 8608 class mean Gd(n0) through the corrected
        Eq. (8) generator (:func:`fieldkit.plant.road.iso.eq8_tracks`).
        ``"obstacle"``: the paper-equivalent one-sided obstacle that reproduces Table 3
        (preset ``"fast-bump"`` of :data:`OBSTACLE_PRESETS`: the 1-cos bump 0.1 m x 5 m
        under the left wheels; Table 3 is ``speed_mps=10.0``, ``duration_s=20``);
        ``"obstacle-literal"``: the paper's text (the same bump under both sides; the
        paper's ``speed_mps=1.0``). See :mod:`fieldkit.plant.road.obstacle` and
        :func:`fieldkit.plant.road.obstacle.table3_inputs`. The speed is always used as given.
    speed_mps
        Constant ground speed [m/s], > 0 (20 km/h = 5.556 m/s for Table 4).
    duration_s
        Run length [s], > 0.
    fs_hz
        Sample rate [Hz].
    seed
        Seed of :func:`numpy.random.default_rng` (class roads; obstacles ignore it). Same
        seed, same bytes.
    convention
        ``"iso"`` (correct ISO 8608 PSD, the default for users) or ``"paper"`` (the doubled
        PSD the paper's Table 4 is consistent with). Obstacles ignore it.
    wheelbase_m
        Front-to-rear axle distance [m]; Table 2: a + b = 4.6 m.
    track_m
        Track width [m] (Table 2: 1.9 m). The constant-correlation model of Eq. (8) roads
        does not depend on it; it is kept for the description and the section API.
    left_right_coherence
        Correlation ``rho`` in [-1, 1] of the left and right Eq. (8) noises: cross-spectrum
        ``rho * Gd(n)``, magnitude-squared coherence ``rho**2`` at every wavenumber. The
        default 0 (independent tracks) is what the paper-preset calibration assumes.
        Frequency-dependent coherence belongs to a spatial section
        (:class:`fieldkit.plant.road.section.RoadSection`).
    fade_in_s
        Class roads: the roughness rises from zero over ``speed * fade_in_s`` metres of
        road ahead of the front wheels (:data:`FADE_IN_S`; 0: the stationary road from the
        first sample, a step under a vehicle at rest). Obstacles start flat and ignore it.

    Raises
    ------
    ParameterError
        Unknown road name or convention (the message lists the valid ones).
    RoadError
        Speed, duration, sample rate, wheelbase or coherence out of range.
    """
    name = road.strip().lower()
    if name not in ROAD_NAMES:
        raise unknown_name("road", road, ROAD_NAMES)
    psd_factor(convention)  # validates the convention for every road name
    if name == "obstacle":
        return obstacle_inputs(
            OBSTACLE_PRESETS[DEFAULT_OBSTACLE],
            speed_mps,
            duration_s,
            fs_hz=fs_hz,
            wheelbase_m=wheelbase_m,
        )
    if name == "obstacle-literal":
        return obstacle_inputs(
            OBSTACLE_PRESETS["literal"], speed_mps, duration_s, fs_hz=fs_hz, wheelbase_m=wheelbase_m
        )
    n = _check_run(speed_mps, duration_s, fs_hz, wheelbase_m, what=f"road {name!r}")
    rho = float(left_right_coherence)
    if not -1.0 <= rho <= 1.0:
        raise RoadError(f"road {name!r}: left_right_coherence must be in [-1, 1], got {rho}")
    if not (np.isfinite(track_m) and track_m > 0.0):
        raise RoadError(f"road {name!r}: track_m must be > 0 m, got {track_m!r}")
    cls = road_class(name)
    v = float(speed_mps)
    # Rear delay in samples, D = m + f. The front is generated from m + 1 samples before
    # t = 0 (and one sample past the end, for the forward-difference slope), so the rear is
    # the same series shifted: exact when f == 0, linear interpolation otherwise.
    delay = wheelbase_m * fs_hz / v
    m = int(np.floor(delay))
    frac = delay - m
    if abs(frac - round(frac)) < 1e-9:  # a whole number of samples (to rounding)
        m, frac = round(delay), 0.0
    rng = np.random.default_rng(seed)
    ext = eq8_tracks(cls.gd_n0_m3, v, n + m + 2, fs_hz, rng, convention=convention, rho=rho)
    if not (np.isfinite(fade_in_s) and fade_in_s >= 0.0):
        raise RoadError(f"road {name!r}: fade_in_s must be finite and >= 0 s, got {fade_in_s!r}")
    if fade_in_s > 0.0:
        # ext is the track in space, one sample per v/fs metres; sample m + 1 lies under
        # the front wheels at t = 0. The window rises from there, so the rear wheels read
        # the same faded road through their (interpolated) delay.
        u = np.clip((np.arange(ext.shape[0]) - (m + 1)) / (fs_hz * fade_in_s), 0.0, 1.0)
        ext = ext * (0.5 - 0.5 * np.cos(np.pi * u))[:, None]
    front = ext[m + 1 :]  # samples 0 .. n (n + 1 of them)
    # rear[k] = front(t_k - D dt) = ext at index k + 1 - frac; for frac == 0 that is
    # front[k - m] = ext[k + 1], bit for bit.
    rear = ext[1 : n + 2] if frac == 0.0 else frac * ext[: n + 1] + (1.0 - frac) * ext[1 : n + 2]
    q_ext = np.column_stack([front[:, 0], front[:, 1], rear[:, 0], rear[:, 1]])
    qdot = np.diff(q_ext, axis=0) * fs_hz  # slope of the linear interpolant on [t_k, t_k+1]
    t = np.arange(n) / fs_hz
    desc = f"class-{cls.letter} {convention} seed={seed} v={v:.4g}m/s rho={rho:g}"
    if fade_in_s > 0.0:
        desc += f" fade={fade_in_s:g}s"
    return WheelInputs(t, q_ext[:n].copy(), qdot, np.full(n, v), desc, float(fs_hz))
