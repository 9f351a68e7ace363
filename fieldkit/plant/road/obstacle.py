"""Discrete obstacles: Table 3's obstacle test (paper section 3.1(1)) and its readings.

The printed obstacle (a 0.1 m x 5 m bump under both sides at 1 m/s) gives a small fraction
of Table 3's passive accelerations and no roll; :data:`OBSTACLE_PRESETS` keeps the readings
by name, the default (``"fast-bump"``, road name ``"obstacle"``) being the printed bump under
the left wheels at 10 m/s. Geometry is spatial and the caller's speed is used as given;
each preset's ``nominal_speed_mps`` is the speed its reading is meant for. Why each reading
exists, with the passive figures each gives: ``docs/plant.md`` ("Table 3's obstacle")."""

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
"""Obstacle readings by name (why each exists: ``docs/plant.md``, "Table 3's obstacle")."""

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
