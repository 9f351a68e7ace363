"""Discrete obstacles (Table 3's obstacle test, paper section 3.1(1)).

The paper's text: "an obstacle excitation with a bulge height of 0.1 m and a length of 5 m
... the speed of the sprayer was set at 1 m/s ... a simulation time of 20 s", ptp over the
first 10 s. Read literally (a smooth 0.1 m x 5 m bump under both sides at 1 m/s) this gives
a body ptp of about 0.07-0.17 m/s^2, 50-100x below Table 3's 7.737 m/s^2, and no roll at
all while Table 3 reports 2.052 rad/s^2. Table 3 needs input content near 2 Hz under one
side only. The readings of Table 3's obstacle are kept as presets, all under the left wheels:

``"fast-bump"`` (the default behind the road name ``"obstacle"``)
    The printed 1-cos bump, 0.1 m high and 5 m long, crossed at 10 m/s (the paper's
    "1 m/s" read as 10 m/s). It keeps the printed shape and both dimensions, and it is the
    only reading that reproduces all three passive figures of Table 3 within 15 % with the
    calibrated ``paper`` plant preset: measured (``fieldkit.studies.calibrate_plant.obstacle_check``)
    body -11.7 %, pitch +1.7 %, roll +8.6 %. The match is sensitive to speed (9 m/s: body
    -33 %; 11 m/s: pitch +29 %), because at 10 m/s the rear wheel follows 0.46 s after the
    front one, about one period of the pitch response, and the two interfere.
``"short-bump"``
    A 1-cos bump 0.1 m high and 0.42 m long at 1 m/s (body -9 %, pitch +27 %, roll +14 %).
``"plateau"``
    A 5 m long, 0.1 m high plateau with 0.17 m half-cosine ramps at 1 m/s (body -32 %,
    pitch +54 %, roll +7 %).
``"literal"`` (the road name ``"obstacle-literal"``)
    The text as printed: the 1-cos bump 0.1 m x 5 m under both sides at 1 m/s.

What the speed means: geometry is spatial and the caller's speed is always used as given,
for every road. Each preset's ``nominal_speed_mps`` is the speed at which that reading is
meant to reproduce Table 3, and the speed :func:`obstacle_inputs` and :func:`table3_inputs`
use when none is passed. So Table 3 is ``make_wheel_inputs("obstacle", 10.0, 20.0)`` (CLI:
``--road obstacle --speed 36 --duration 20``), or ``table3_inputs()``; the literal text is
``make_wheel_inputs("obstacle-literal", 1.0, 20.0)``. The obstacle starts ``start_m`` ahead
of the front axle, so the front wheels reach it at ``start_m / v`` s (1 s for every preset
at its nominal speed) and the first 10 s hold the whole event of every preset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from fieldkit.core.errors import RoadError, unknown_name
from fieldkit.plant.road.inputs import WheelInputs

FloatArray = NDArray[np.float64]

SHAPES: tuple[str, ...] = ("cosine", "plateau")
SIDES: tuple[str, ...] = ("left", "right", "both")


@dataclass(frozen=True)
class ObstacleSpec:
    """Geometry of one obstacle across the path.

    Attributes
    ----------
    shape
        ``"cosine"``: ``q = h/2 * (1 - cos(2 pi s / length))`` for ``0 <= s <= length``.
        ``"plateau"``: half-cosine ramp up over ``ramp_m``, flat at ``height_m`` for
        ``length_m``, half-cosine ramp down over ``ramp_m`` (C1-continuous, so ``qdot`` is
        continuous and bounded by ``pi*h*v/(2*ramp)``).
    height_m
        Height [m].
    length_m
        Base length of the cosine bump, or flat-top length of the plateau [m].
    ramp_m
        Length of each plateau ramp [m]; must be 0 for ``"cosine"``.
    side
        Which wheels cross it: ``"left"`` (FL, RL), ``"right"`` (FR, RR) or ``"both"``.
    start_m
        Distance from the front axle at t = 0 to the obstacle's start [m].
    nominal_speed_mps
        Speed the reading is meant for (Table 3) [m/s]; used when no speed is given.
    """

    shape: str = "plateau"
    height_m: float = 0.1
    length_m: float = 5.0
    ramp_m: float = 0.17
    side: str = "left"
    start_m: float = 1.0
    nominal_speed_mps: float = 1.0

    def __post_init__(self) -> None:
        if self.shape not in SHAPES:
            raise unknown_name("obstacle shape", self.shape, SHAPES)
        if self.side not in SIDES:
            raise unknown_name("obstacle side", self.side, SIDES)
        if not (np.isfinite(self.height_m) and self.length_m > 0.0):
            raise RoadError(
                f"ObstacleSpec: height_m must be finite and length_m > 0 [m], got "
                f"{self.height_m}, {self.length_m}"
            )
        if self.shape == "plateau" and not self.ramp_m > 0.0:
            raise RoadError(f"ObstacleSpec: a plateau needs ramp_m > 0 [m], got {self.ramp_m}")
        if self.shape == "cosine" and self.ramp_m != 0.0:
            raise RoadError("ObstacleSpec: ramp_m must be 0 for a cosine bump")
        if not (self.start_m >= 0.0 and self.nominal_speed_mps > 0.0):
            raise RoadError("ObstacleSpec: start_m must be >= 0 [m], nominal_speed_mps > 0")

    @property
    def total_length_m(self) -> float:
        """Length along the path from the obstacle's start to its end [m]."""
        return self.length_m + 2.0 * self.ramp_m

    def profile(self, s_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Height [m] and slope dq/ds [-] at distances ``s_m`` past the obstacle's start."""
        s = np.asarray(s_m, dtype=np.float64)
        h = self.height_m
        q = np.zeros_like(s)
        dq = np.zeros_like(s)
        if self.shape == "cosine":
            k = 2.0 * np.pi / self.length_m
            on = (s >= 0.0) & (s <= self.length_m)
            q[on] = 0.5 * h * (1.0 - np.cos(k * s[on]))
            dq[on] = 0.5 * h * k * np.sin(k * s[on])
            return q, dq
        r = self.ramp_m
        k = np.pi / r
        up = (s >= 0.0) & (s < r)
        top = (s >= r) & (s <= r + self.length_m)
        down_s = s - (r + self.length_m)
        down = (down_s > 0.0) & (down_s <= r)
        q[up] = 0.5 * h * (1.0 - np.cos(k * s[up]))
        dq[up] = 0.5 * h * k * np.sin(k * s[up])
        q[top] = h
        q[down] = 0.5 * h * (1.0 + np.cos(k * down_s[down]))
        dq[down] = -0.5 * h * k * np.sin(k * down_s[down])
        return q, dq


OBSTACLE_PRESETS: dict[str, ObstacleSpec] = {
    "fast-bump": ObstacleSpec(shape="cosine", ramp_m=0.0, start_m=10.0, nominal_speed_mps=10.0),
    "short-bump": ObstacleSpec(shape="cosine", length_m=0.42, ramp_m=0.0),
    "plateau": ObstacleSpec(),
    "literal": ObstacleSpec(shape="cosine", ramp_m=0.0, side="both"),
}
"""Obstacle readings by name (see the module docstring for why each exists)."""

DEFAULT_OBSTACLE = "fast-bump"
"""Preset behind the road name ``"obstacle"``."""


def obstacle_preset(name: str) -> ObstacleSpec:
    """Look up an obstacle preset; the error lists the valid names."""
    try:
        return OBSTACLE_PRESETS[name]
    except KeyError:
        raise unknown_name("obstacle preset", name, tuple(OBSTACLE_PRESETS)) from None


def obstacle_inputs(
    spec: ObstacleSpec | str,
    speed_mps: float | None = None,
    duration_s: float = 20.0,
    *,
    fs_hz: float = 1000.0,
    wheelbase_m: float = 4.6,
) -> WheelInputs:
    """Wheel inputs of a run at constant speed over one obstacle.

    The front axle is at ``x = v t`` and the rear at ``x - wheelbase``: the rear wheels see
    the same spatial profile exactly, ``wheelbase / v`` s later.

    Parameters
    ----------
    spec
        An :class:`ObstacleSpec` or a preset name (:data:`OBSTACLE_PRESETS`).
    speed_mps
        Constant speed [m/s]; ``None`` uses ``spec.nominal_speed_mps``.
    duration_s
        Run length [s] (Table 3: 20 s).
    fs_hz
        Sample rate [Hz].
    wheelbase_m
        Front-to-rear axle distance [m] (Table 2: a + b = 4.6 m).
    """
    ob = obstacle_preset(spec) if isinstance(spec, str) else spec
    v = ob.nominal_speed_mps if speed_mps is None else float(speed_mps)
    n = _check_run(v, duration_s, fs_hz, wheelbase_m, what="obstacle")
    t = np.arange(n) / fs_hz
    x_front = v * t - ob.start_m
    q = np.zeros((n, 4))
    qdot = np.zeros((n, 4))
    left, right = ob.side in ("left", "both"), ob.side in ("right", "both")
    for axle, x in ((0, x_front), (2, x_front - wheelbase_m)):
        h, slope = ob.profile(x)
        for side, on in ((0, left), (1, right)):
            if on:
                q[:, axle + side] = h
                qdot[:, axle + side] = slope * v
    desc = (
        f"obstacle {ob.shape} h={ob.height_m:g}m L={ob.length_m:g}m ramp={ob.ramp_m:g}m "
        f"side={ob.side} v={v:g}m/s"
    )
    return WheelInputs(t, q, qdot, np.full(n, v), desc, float(fs_hz))


def table3_inputs(
    road: str = "obstacle", *, fs_hz: float = 1000.0, wheelbase_m: float = 4.6
) -> WheelInputs:
    """Wheel inputs of Table 3's obstacle test: 20 s at the reading's nominal speed.

    Parameters
    ----------
    road
        ``"obstacle"`` (the paper-equivalent reading, 10 m/s), ``"obstacle-literal"`` (the
        printed text, 1 m/s) or an :data:`OBSTACLE_PRESETS` name.
    fs_hz
        Sample rate [Hz].
    wheelbase_m
        Axle distance [m].
    """
    name = {"obstacle": DEFAULT_OBSTACLE, "obstacle-literal": "literal"}.get(road, road)
    return obstacle_inputs(obstacle_preset(name), None, 20.0, fs_hz=fs_hz, wheelbase_m=wheelbase_m)


def _check_run(
    speed_mps: float, duration_s: float, fs_hz: float, wheelbase_m: float, *, what: str
) -> int:
    """Validate the common run arguments and return the number of samples."""
    if not (np.isfinite(speed_mps) and speed_mps > 0.0):
        raise RoadError(
            f"{what}: speed must be a finite number > 0 m/s, got {speed_mps!r}; "
            "a standing vehicle has no road input"
        )
    if not (np.isfinite(duration_s) and duration_s > 0.0):
        raise RoadError(f"{what}: duration must be a finite number > 0 s, got {duration_s!r}")
    if not (np.isfinite(fs_hz) and fs_hz > 0.0):
        raise RoadError(f"{what}: sample rate must be > 0 Hz, got {fs_hz!r}")
    if not (np.isfinite(wheelbase_m) and wheelbase_m >= 0.0):
        raise RoadError(f"{what}: wheelbase must be >= 0 m, got {wheelbase_m!r}")
    n = round(duration_s * fs_hz)
    if n < 2:
        raise RoadError(f"{what}: duration {duration_s} s at {fs_hz} Hz gives fewer than 2 samples")
    return n
