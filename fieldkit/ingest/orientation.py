"""Orientation of a raw IMU: accelerometer, gyro and (where there is one) magnetometer in,
body-to-world unit quaternions ``(x, y, z, w)`` out, world z up (ENU), the convention of the
IMU's recorded quaternion that :func:`fieldkit.ingest.derive.pitch_roll` reads.

The filter is x-io's Fusion AHRS (``imufusion``, a C core): a complementary filter, set on
the gravity of the first :data:`INITIAL_GRAVITY_S` (a cold start, exact at rest), whose gain
ramps from 10 to :attr:`OrientationSettings.gain` over its first 3 s (a start in motion is
pulled in), and which ignores the accelerometer while it disagrees with the gyro by more
than the rejection angle (the sprayer's sustained accelerations), the magnetometer likewise.
It is chosen over the pure-Python ``ahrs`` package because it is as accurate on roll, far
more on pitch (it rejects sustained accelerations) and ~70x faster
(``benchmarks/bench_orientation.py``, figures in ``docs/orientation.md``).

Gyro bias: Fusion's own bias estimator (``imufusion.Bias``) learns only while the gyro stays
below 3 deg/s for 3 s, which a sprayer in the field never does. Offline, the whole run is at
hand, so :func:`estimate_orientation` runs the filter twice: a first pass over the leading
:attr:`OrientationSettings.bias_window_s` estimates the bias as the mean of the filter's
accelerometer feedback (in steady state the feedback cancels the bias), the second pass
runs from a cold start on the de-biased gyro. The bias along gravity is not observable from
the accelerometer; it only turns the heading.

Speed: ``imufusion`` has no batch call; one Python call per sample is fast only with
float32 arrays (float64 rows cost a conversion each: 1.4 us against 0.4 us a call), so the
inputs are cast once and the calls chained in a list comprehension: ~2 s for an hour at
200 Hz (> 1000x real time) on one core.

The per-sample step is taken from the stamps: steps that are not positive or longer than
:attr:`OrientationSettings.max_step_factor` nominal periods are replaced by the nominal
period and counted; a nominal rate outside ``[min_rate_hz, max_rate_hz]`` is refused.
:func:`imu_motion_flags` flags an IMU that never moves or saturates for the whole run.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import imufusion
import numpy as np
from numpy.typing import ArrayLike, NDArray

from fieldkit.core.errors import IngestError
from fieldkit.core.run import QualityFlag
from fieldkit.recording.channelmap import IMU_ORIENTATION_KEY, IMU_ORIENTATIONS
from fieldkit.sensors.analog import G_MPS2
from fieldkit.sensors.imu import quat_from_rpy

LIBRARY = "imufusion"
"""The AHRS library behind :func:`estimate_orientation`."""
STARTUP_S = 3.0
"""Length of Fusion's start-up gain ramp [s] (fixed in the library); the bias pass skips it."""
MAX_ACCEL_MPS2 = 1e4
"""Largest specific force accepted [m/s^2] (~1000 g: beyond any IMU's range)."""
MAX_GYRO_RPS = 1e3
"""Largest body rate accepted [rad/s] (~57 000 deg/s: beyond any gyro's range)."""
INITIAL_GRAVITY_S = 0.25
"""Leading stretch whose mean specific force sets the initial roll and pitch [s]."""
FLAT_GYRO_RPS = 1e-4
"""Peak-to-peak of every gyro axis below which the gyro is flat-lined [rad/s] (a live MEMS
gyro's noise alone spans ~1e-2 rad/s)."""
FLAT_ACCEL_MPS2 = 1e-3
"""Peak-to-peak of every accelerometer axis below which it is flat-lined [m/s^2]."""
SATURATED_FRACTION = 0.99
"""Fraction of samples with an axis at its run maximum above which the IMU saturates for
the whole run [-]."""


@dataclass(frozen=True)
class OrientationSettings:
    """How the orientation of a raw IMU is estimated (the reasons: ``docs/orientation.md``)."""

    gain: float = 0.5
    """Fusion's gain [-]: the weight of the accelerometer against the gyro (Fusion's default;
    0.2 is worse on the synthetic truth, 1.0 marginally better but twice as quick to follow
    an acceleration below the rejection angle)."""
    acceleration_rejection_deg: float = 3.0
    """Angle between measured and estimated gravity beyond which the accelerometer is
    ignored [deg]: 3 deg is a 0.5 m/s^2 sustained horizontal acceleration, a sprayer
    pulling away (Fusion's suggested 10 deg lets 1.7 m/s^2 tilt the estimate)."""
    magnetic_rejection_deg: float = 10.0
    """Same for the magnetometer's heading [deg]."""
    rejection_timeout_s: float = 5.0
    """Longest time a sensor is ignored before the filter re-initialises on it [s]."""
    bias_window_s: float = 60.0
    """Leading part of the recording the gyro bias is estimated over [s] (bounds the cost of
    the first pass: 1/60 of an hour's recording)."""
    min_bias_window_s: float = 5.0
    """Shortest stretch after the start-up ramp the bias is estimated from [s]; shorter
    recordings keep the gyro as it is."""
    max_step_factor: float = 10.0
    """Longest accepted step between stamps, in nominal periods [-]."""
    min_rate_hz: float = 1.0
    """Lowest nominal IMU rate accepted [Hz]."""
    max_rate_hz: float = 10_000.0
    """Highest nominal IMU rate accepted [Hz]."""


@dataclass(frozen=True)
class OrientationEstimate:
    """The estimated orientation of every sample and how it is obtained."""

    q_xyzw: NDArray[np.float64]
    """Body-to-world unit quaternions ``(x, y, z, w)``, (n, 4) [-]."""
    gyro_bias_rps: NDArray[np.float64]
    """Gyro bias removed before the second pass, body frame [rad/s], (3,)."""
    rate_hz: float
    """Nominal rate from the median step of the stamps [Hz]."""
    n_bad_steps: int
    """Steps not positive or longer than ``max_step_factor`` periods (nominal step used)."""
    n_magnetometer: int
    """Samples fused with a magnetometer reading."""
    settings: OrientationSettings

    def metadata(self, reason: str) -> dict[str, Any]:
        """What a run's metadata records under ``"orientation"``."""
        return {
            "source": "estimated",
            "library": f"{LIBRARY} {library_version()}",
            "settings": asdict(self.settings),
            "reason": reason,
            "gyro_bias_rps": [float(b) for b in self.gyro_bias_rps],
            "rate_hz": self.rate_hz,
            "magnetometer_samples": self.n_magnetometer,
            "bad_steps": self.n_bad_steps,
        }


def library_version() -> str:
    """Installed version of :data:`LIBRARY`."""
    try:
        return version(LIBRARY)
    except PackageNotFoundError:  # pragma: no cover - imported above, so installed
        return "unknown"


def _steps_s(
    t_ns: NDArray[np.int64], s: OrientationSettings, where: str
) -> tuple[NDArray[np.float64], float, int]:
    """Per-sample integration step to the next sample [s] (the last sample gets the nominal
    one), the nominal rate [Hz] and the number of steps replaced."""
    d = np.diff(t_ns).astype(np.float64) * 1e-9
    pos = d[d > 0]
    if pos.size == 0:
        raise IngestError(f"{where}: no two increasing stamps; no rate to integrate the gyro at")
    nominal = float(np.median(pos))
    rate = 1.0 / nominal
    if not s.min_rate_hz <= rate <= s.max_rate_hz:
        raise IngestError(
            f"{where}: nominal IMU rate {rate:.6g} Hz (median step {nominal:.6g} s) is outside "
            f"[{s.min_rate_hz:g}, {s.max_rate_hz:g}] Hz; check the stamps (or the time base)"
        )
    bad = ~((d > 0) & (d <= s.max_step_factor * nominal))
    d[bad] = nominal
    return np.concatenate([d, [nominal]]), rate, int(np.count_nonzero(bad))


def _fusion(settings: OrientationSettings, rate_hz: float) -> imufusion.Ahrs:
    ahrs = imufusion.Ahrs()
    ahrs.set_settings(
        imufusion.AhrsSettings(
            sample_rate=rate_hz,
            convention=imufusion.CONVENTION_ENU,
            gain=settings.gain,
            gyroscope_range=0.0,  # a foreign IMU's range is unknown: no over-range recovery
            acceleration_rejection=settings.acceleration_rejection_deg,
            magnetic_rejection=settings.magnetic_rejection_deg,
            rejection_timeout=settings.rejection_timeout_s,
        )
    )
    return ahrs


def _run(
    settings: OrientationSettings,
    rate_hz: float,
    dt_s: NDArray[np.float64],
    gyro_dps: NDArray[np.float32],
    accel_g: NDArray[np.float32],
    mag: NDArray[np.float32] | None,
) -> NDArray[np.float64]:
    """One pass of Fusion from a cold start, its quaternion set on the gravity of the first
    :data:`INITIAL_GRAVITY_S` (the mean specific force: exact at rest, vibration averaged in
    motion; heading 0); quaternions ``(w, x, y, z)`` as Fusion gives them.

    Fusion's update ``k`` takes the state at ``t_k``, the accelerometer at ``t_k`` and the
    gyro over the step to ``t_{k+1}``: its result is the orientation at ``t_{k+1}``, so
    sample ``k`` gets the result of update ``k - 1`` (exact for a constant rate, even with
    jittered stamps)."""
    ahrs = _fusion(settings, rate_hz)
    if accel_g.shape[0] == 0:
        return np.zeros((0, 4))
    first = accel_g[: max(1, round(INITIAL_GRAVITY_S * rate_hz))]
    mean: NDArray[np.float64] = np.asarray(np.mean(first, axis=0, dtype=np.float64))
    ax, ay, az = (float(v) for v in mean)
    q0 = quat_from_rpy(np.arctan2(ay, az), np.arctan2(-ax, np.hypot(ay, az)), 0.0)
    ahrs.set_quaternion(np.array([q0[3], q0[0], q0[1], q0[2]], dtype=np.float32))
    q_init = ahrs.get_quaternion().astype(np.float64)
    period = ahrs.set_sample_period
    dts = dt_s.tolist()
    if mag is None:
        rows = [
            period(dt).update_no_magnetometer(g, a).get_quaternion()
            for dt, g, a in zip(dts, gyro_dps, accel_g, strict=True)
        ]
    else:
        finite: NDArray[np.bool_] = np.asarray(np.isfinite(mag).all(axis=1))
        have: list[bool] = [bool(v) for v in finite]
        rows = [
            (
                period(dt).update(g, a, m) if ok else period(dt).update_no_magnetometer(g, a)
            ).get_quaternion()
            for dt, g, a, m, ok in zip(dts, gyro_dps, accel_g, mag, have, strict=True)
        ]
    return np.vstack([q_init[None, :], np.asarray(rows[:-1], dtype=np.float64).reshape(-1, 4)])


def _gravity_body(q_wxyz: NDArray[np.float64]) -> NDArray[np.float64]:
    """World z (up) expressed in the body frame: the third row of ``R(q)``."""
    w, x, y, z = q_wxyz.T
    return np.column_stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)])


def _as_triad(x: ArrayLike, n: int, name: str, where: str) -> NDArray[np.float64]:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape != (n, 3):
        raise IngestError(f"{where}: {name} has shape {arr.shape}, expected ({n}, 3)")
    return arr


def estimate_orientation(
    t_ns: ArrayLike,
    accel_mps2: ArrayLike,
    gyro_rps: ArrayLike,
    mag: ArrayLike | None = None,
    *,
    settings: OrientationSettings | None = None,
    where: str = "<imu>",
) -> OrientationEstimate:
    """Estimate the orientation of every IMU sample from a cold start.

    Parameters
    ----------
    t_ns
        Stamps [ns], int64, increasing (n,).
    accel_mps2
        Specific force in the body frame [m/s^2] (+g on z at rest, level), (n, 3).
    gyro_rps
        Body rates [rad/s], (n, 3).
    mag
        Magnetic field in the body frame, (n, 3), in any unit (only its direction is used);
        rows with NaN are fused without it. None: no magnetometer (the heading then starts
        at 0 and drifts with the gyro's bias along gravity).
    settings
        Filter settings (:class:`OrientationSettings` by default).
    where
        File and topic, for errors.

    Raises
    ------
    IngestError
        Fewer than two samples, arrays of the wrong shape, non-finite values, or stamps
        whose nominal rate is out of bounds.
    """
    s = settings or OrientationSettings()
    t = np.asarray(t_ns, dtype=np.int64)
    n = t.size
    if n < 2:
        raise IngestError(f"{where}: {n} IMU samples; an orientation needs at least two")
    acc = _as_triad(accel_mps2, n, "linear_acceleration", where)
    gyr = _as_triad(gyro_rps, n, "angular_velocity", where)
    for name, arr, limit, unit in (
        ("linear_acceleration", acc, MAX_ACCEL_MPS2, "m/s^2"),
        ("angular_velocity", gyr, MAX_GYRO_RPS, "rad/s"),
    ):
        if not np.isfinite(arr).all():
            raise IngestError(f"{where}: {name} holds NaN or inf; bridge them first")
        if np.any(np.abs(arr) > limit):
            raise IngestError(
                f"{where}: {name} reaches {float(np.max(np.abs(arr))):.3g} {unit}, beyond any "
                f"IMU's range ({limit:g} {unit}): not a reading in SI; check the unit and "
                "the channel map"
            )
    m32: NDArray[np.float32] | None = None
    if mag is not None:
        m = _as_triad(mag, n, "magnetic_field", where)
        m = np.where(np.isfinite(m).all(axis=1, keepdims=True), m, np.nan)
        scale = float(np.nanmax(np.abs(m))) if np.isfinite(m).any() else 0.0
        if scale > 0:  # a unit near 1 for float32; all-zero readings: no magnetometer
            m32 = np.ascontiguousarray(m / scale, dtype=np.float32)
    dt, rate, n_bad = _steps_s(t, s, where)
    a32 = np.ascontiguousarray(acc / G_MPS2, dtype=np.float32)
    bias = np.zeros(3)
    n_bias = min(n, round(s.bias_window_s * rate))
    skip = round(STARTUP_S * rate)
    if n_bias - skip >= s.min_bias_window_s * rate:
        g32 = np.ascontiguousarray(np.degrees(gyr[:n_bias]), dtype=np.float32)
        q1 = _run(s, rate, dt[:n_bias], g32, a32[:n_bias], None)
        norm = np.linalg.norm(acc[skip:n_bias], axis=1, keepdims=True)
        a_hat = acc[skip:n_bias] / np.where(norm > 0, norm, np.inf)  # zero: Fusion skips it
        g_hat = _gravity_body(q1[skip:])
        feedback = np.cross(a_hat, g_hat)
        # Fusion ignores the accelerometer beyond the rejection angle (0: never): so does the mean
        limit = s.acceleration_rejection_deg if s.acceleration_rejection_deg > 0 else 90.0
        keep = np.linalg.norm(feedback, axis=1) < np.sin(np.radians(min(limit, 90.0)))
        keep &= norm[:, 0] > 0
        if np.count_nonzero(keep) >= s.min_bias_window_s * rate:
            # a rejected sample feeds back nothing: the mean is over every sample
            bias = -s.gain * np.sum(feedback[keep], axis=0) / keep.size
    g32 = np.ascontiguousarray(np.degrees(gyr - bias), dtype=np.float32)
    q = _run(s, rate, dt, g32, a32, m32)
    q_xyzw = np.column_stack([q[:, 1:], q[:, :1]])
    q_xyzw /= np.linalg.norm(q_xyzw, axis=1, keepdims=True)
    n_mag = 0 if m32 is None else int(np.count_nonzero(np.isfinite(m32).all(axis=1)))
    return OrientationEstimate(q_xyzw, bias, rate, n_bad, n_mag, s)


def magnetometer_on_stamps(
    t_ns: ArrayLike, mag_t_ns: ArrayLike, mag: ArrayLike, *, max_gap_s: float = 0.1
) -> NDArray[np.float64]:
    """Magnetometer readings at the IMU's stamps, (n, 3): the same row where the stamps are
    equal, else linearly interpolated between readings at most ``max_gap_s`` [s] apart;
    NaN where no reading is that close (the filter then runs without it)."""
    t = np.asarray(t_ns, dtype=np.int64)
    tm = np.asarray(mag_t_ns, dtype=np.int64)
    m = np.asarray(mag, dtype=np.float64)
    if tm.size == t.size and np.array_equal(tm, t):
        return m.copy()
    order = np.argsort(tm, kind="stable")
    tm, m = tm[order], m[order]
    ok = np.isfinite(m).all(axis=1)
    tm, m = tm[ok], m[ok]
    out = np.full((t.size, 3), np.nan)
    if tm.size < 2:
        return out
    x = (tm - tm[0]).astype(np.float64)
    xi = (t - tm[0]).astype(np.float64)
    for j in range(3):
        out[:, j] = np.interp(xi, x, m[:, j], left=np.nan, right=np.nan)
    k = np.clip(np.searchsorted(tm, t), 1, tm.size - 1)
    gap = (tm[k] - tm[k - 1]) * 1e-9
    out[gap > max_gap_s] = np.nan
    return out


def imu_motion_flags(
    accel_mps2: ArrayLike, gyro_rps: ArrayLike, *, source: str, topic: str
) -> list[QualityFlag]:
    """``error`` flags for an IMU that never moves (gyro and accelerometer flat-lined: a
    stuck or unpowered sensor, not a vehicle at rest, whose noise alone moves them) or that
    saturates for the whole run (an axis at its run maximum in more than
    :data:`SATURATED_FRACTION` of the samples)."""
    acc = np.asarray(accel_mps2, dtype=np.float64)
    gyr = np.asarray(gyro_rps, dtype=np.float64)
    where = f"{source} [{topic}]"
    rows = np.isfinite(acc).all(axis=1) & np.isfinite(gyr).all(axis=1)
    if np.count_nonzero(rows) < 2:  # nothing to judge: the non-finite flags say why
        return []
    acc, gyr = acc[rows], gyr[rows]
    span_a = np.ptp(acc, axis=0)
    span_g = np.ptp(gyr, axis=0)
    if np.all(span_a < FLAT_ACCEL_MPS2) and np.all(span_g < FLAT_GYRO_RPS):
        return [
            QualityFlag(
                "imu_at_rest",
                topic,
                f"{where}: accelerometer and gyro are flat-lined over the whole run (spans "
                f"{float(np.max(span_a)):.3g} m/s^2, {float(np.max(span_g)):.3g} rad/s): "
                "the IMU recorded no motion and its orientation is unknown; check the IMU's "
                "power and connection, or map the right topic",
                "error",
            )
        ]
    flags = []
    for name, arr, unit, span, flat in (
        ("accelerometer", acc, "m/s^2", span_a, FLAT_ACCEL_MPS2),
        ("gyro", gyr, "rad/s", span_g, FLAT_GYRO_RPS),
    ):
        if np.all(span < flat):
            flags.append(
                QualityFlag(
                    "imu_flatlined",
                    topic,
                    f"{where}: the {name} is flat-lined over the whole run (span "
                    f"{float(np.max(span)):.3g} {unit}) while the other sensor moves: it is "
                    "stuck, so the orientation is unreliable; check the IMU",
                    "error",
                )
            )
            continue
        rail = np.max(np.abs(arr), axis=0)
        at_rail = (np.abs(arr) >= rail * (1.0 - 1e-6)) & (rail > 0)
        frac = float(np.mean(at_rail.any(axis=1)))
        if frac > SATURATED_FRACTION:
            flags.append(
                QualityFlag(
                    "imu_saturated",
                    topic,
                    f"{where}: the {name} sits at its limit ({float(np.max(rail)):.4g} {unit}) "
                    f"in {100 * frac:.1f} % of the samples: saturated for the whole run, so "
                    "tilt and motion are unknown; check its range setting and mounting",
                    "error",
                )
            )
    return flags


ORIENTATION_REQUESTS = IMU_ORIENTATIONS
"""Values of a channel map's ``[imu] orientation`` (see :mod:`fieldkit.recording.channelmap`)."""
REQUEST_KEY = IMU_ORIENTATION_KEY
"""Recording metadata key in which a channel map passes its ``[imu] orientation`` on."""
UNIT_TOLERANCE = 0.05
"""Largest deviation of a recorded quaternion's norm from 1 that is still an orientation [-]
(float32 quaternions are within 1e-6; zeros or garbage are far off)."""


@dataclass(frozen=True)
class IngestOrientation:
    """The orientation ingest uses for every IMU message, and its record."""

    q_xyzw: NDArray[np.float64]
    """Unit quaternions ``(x, y, z, w)``, one per IMU message (n, 4)."""
    metadata: dict[str, Any]
    """The run metadata's ``"orientation"`` entry."""
    flags: list[QualityFlag]


def ingest_orientation(
    recorded: NDArray[np.float64] | None,
    t_ns: NDArray[np.int64],
    keep: NDArray[np.intp],
    accel_mps2: NDArray[np.float64],
    gyro_rps: NDArray[np.float64],
    mag: NDArray[np.float64] | None,
    *,
    request: str,
    source: str,
    topic: str,
    settings: OrientationSettings | None = None,
) -> IngestOrientation:
    """The recorded quaternions where they are usable and not overruled, else the estimate.

    Parameters
    ----------
    recorded
        The IMU's quaternions ``(x, y, z, w)`` (n, 4), NaN already bridged; None if the
        messages carry no orientation field.
    t_ns, keep
        The cleaned stamps [ns] and the indices of the messages they belong to.
    accel_mps2, gyro_rps, mag
        Body-frame specific force [m/s^2], rates [rad/s] and magnetic field (any unit) of
        all n messages; ``mag`` None or NaN rows where there is none.
    request
        ``"recorded"`` (estimate only where the quaternions are absent, zero or not unit) or
        ``"estimate"`` (always), from the channel map.
    source, topic
        For the flags and errors.
    """
    where = f"{source} [{topic}]"
    if request not in ORIENTATION_REQUESTS:
        raise IngestError(
            f"{where}: orientation request {request!r} must be one of {ORIENTATION_REQUESTS}"
        )
    n = accel_mps2.shape[0]
    flags = imu_motion_flags(accel_mps2[keep], gyro_rps[keep], source=source, topic=topic)
    if recorded is None:
        reason = "the IMU messages carry no orientation"
    else:
        norms = np.linalg.norm(recorded, axis=1)
        bad = ~(np.isfinite(norms) & (np.abs(norms - 1.0) <= UNIT_TOLERANCE))
        n_bad = int(np.count_nonzero(bad))
        if request == "estimate":
            reason = 'the channel map asks for it ([imu] orientation = "estimate")'
        elif n_bad == n:
            reason = f"all {n} quaternions are zero or not unit"
        elif n_bad:
            reason = f"{n_bad} of {n} quaternions are zero or not unit"
            flags.append(
                QualityFlag(
                    "orientation_estimated",
                    topic,
                    f"{where}: {reason}; the orientation of every message is estimated from "
                    "the accelerometer and gyro instead (check the IMU's AHRS output)",
                )
            )
        else:
            q = recorded / norms[:, None]
            md = {"source": "recorded", "reason": "the recording's quaternions are unit"}
            return IngestOrientation(q, md, flags)
    m = None if mag is None else mag[keep]
    est = estimate_orientation(
        t_ns, accel_mps2[keep], gyro_rps[keep], m, settings=settings, where=where
    )
    q_all = np.empty((n, 4))
    # messages dropped by the stamp cleaning take the nearest kept one (never used)
    q_all[:] = est.q_xyzw[np.clip(np.searchsorted(keep, np.arange(n)), 0, keep.size - 1)]
    q_all[keep] = est.q_xyzw
    if est.n_bad_steps:
        flags.append(
            QualityFlag(
                "orientation_steps",
                topic,
                f"{where}: {est.n_bad_steps} steps between stamps are not positive or longer "
                f"than {est.settings.max_step_factor:g} periods; the orientation is "
                "integrated over the nominal period there",
            )
        )
    return IngestOrientation(q_all, est.metadata(reason), flags)
